"""Retarget DATA.h5 -> OUT.h5 with RetargetConfig overrides as JSON, e.g. {\"grasp_centred\": false, \"squeeze_depth\": 0.0}."""
import sys, json
from dextag.retarget.reference import RetargetConfig, retarget_dataset
kw = json.loads(sys.argv[3])
print(retarget_dataset(sys.argv[1], sys.argv[2], RetargetConfig(**kw), progress=False)["tip_residual_mean_mm"])
