"""`dextag view PATH`: a browser viewer (viser) of a dataset, a reference file or an eval run's saved rollouts."""
