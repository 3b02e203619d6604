"""Gate recall per finger: P(tactile gate | true pad contact), P(gate | no contact). python gate_recall.py DATA.h5"""
import sys, numpy as np
from dextag.data.store import open_dataset
from dextag.retarget.reference import demo_gates
ds = open_dataset(sys.argv[1])
tp = np.zeros(5); fn = np.zeros(5); fp = np.zeros(5); tn = np.zeros(5)
for i in ds.demo_ids:
    d = ds.load(i); g = demo_gates(d); c = np.asarray(d.extras["true_contact"]).astype(bool)
    n = min(len(g), len(c)); g, c = g[:n], c[:n]
    tp += (g & c).sum(0); fn += (~g & c).sum(0); fp += (g & ~c).sum(0); tn += (~g & ~c).sum(0)
print("recall  P(gate|contact)", (tp / (tp + fn)).round(3))
print("false   P(gate|no contact)", (fp / (fp + tn)).round(3))
print("contact share", ((tp + fn) / (tp + fn + fp + tn)).round(3))
