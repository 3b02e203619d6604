"""A ring buffer of simulation states the policy itself reached while tracking, for training starts.

Reference state initialisation (RSI) puts a world at a reference frame: the robot at the retargeted joints
and the object at its reference pose. Once the object is in the hand that state is rarely physical: the
retargeted thumb of the clean synthetic pen demos misses the pen by 9-14 mm at every writing frame and the
squeezed fingers sit inside it, so the pen falls out within 5-10 control steps (measured 2026-12-20 on 10
references, open-loop replay from the first writing frame). Those starts teach nothing about the later
phases; the policy reaches them only from frame 0.

The bank keeps (every `every` steps of a running episode) the full state of worlds that have not terminated:
qpos, qvel, reference index, frame, and the policy inputs that carry history (last action, the critic's
proprioception-action history). A start drawn from the bank restores such a state: the policy practises
the phase it reached, from a grasp it made itself. Entries are overwritten oldest first.
"""

from __future__ import annotations

import torch

Tensor = torch.Tensor

FIELDS = ("qpos", "qvel", "ref", "t", "last_action", "history")


class StateBank:
    def __init__(self, size: int, device="cpu"):
        self.size, self.device = int(size), torch.device(device)
        self.data: dict[str, Tensor] = {}
        self.count = 0  # entries written so far (the buffer holds min(count, size))
        self.next = 0

    def __len__(self) -> int:
        return min(self.count, self.size)

    def add(self, **rows: Tensor) -> None:
        """Append k states: every field of `FIELDS` as a (k, ...) tensor."""
        k = len(rows["ref"])
        if k == 0:
            return
        if k > self.size:  # keep the last `size`
            rows = {name: v[-self.size:] for name, v in rows.items()}
            k = self.size
        if not self.data:
            self.data = {name: torch.zeros((self.size,) + tuple(rows[name].shape[1:]), dtype=rows[name].dtype,
                                           device=self.device) for name in FIELDS}
        slots = (self.next + torch.arange(k, device=self.device)) % self.size
        for name in FIELDS:
            self.data[name][slots] = rows[name].to(self.device)
        self.next = int((self.next + k) % self.size)
        self.count += k

    def sample(self, k: int, generator: torch.Generator | None = None) -> dict[str, Tensor]:
        """k entries drawn uniformly (with replacement) from those held."""
        idx = torch.randint(0, len(self), (k,), generator=generator, device=self.device)
        return {name: v[idx] for name, v in self.data.items()}
