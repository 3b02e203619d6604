"""Budget presets and the curriculum compressed to a budget's length."""

from dextag.constants import TABLE_FORCE_SCHEDULE
from dextag.rl.budgets import BUDGETS, curriculum_schedule, resolve_budget


def test_curriculum_unchanged_at_paper_budget():
    assert curriculum_schedule(TABLE_FORCE_SCHEDULE, BUDGETS["paper"]) == TABLE_FORCE_SCHEDULE


def test_curriculum_compressed_to_a_cpu_budget():
    # 393 216 env steps at the cpu layout (1024 envs x 24 steps) = 16 iterations = 384 vec steps; the paper's
    # run has 6 250 x 24 = 150 000
    b = resolve_budget("393216")
    assert b.vec_steps == 384
    assert BUDGETS["paper"].vec_steps == 150_000
    # 10 000 * 384 / 150 000 = 25.6 -> 26, 20 000 -> 51.2 -> 51; the limits themselves are the paper's
    assert curriculum_schedule(TABLE_FORCE_SCHEDULE, b) == ((0, 500.0), (26, 100.0), (51, 50.0))
