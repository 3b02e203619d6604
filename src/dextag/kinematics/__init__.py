"""Batched torch kinematics of the robot's serial chains: forward kinematics of the WUJI hand and the xArm7
(`kinematics.chain`), damped least-squares IK (`kinematics.ik`).

Below `synth` (the human hand is a scaled WUJI chain) and `retarget` (fingertips -> joints), which both use them.
"""
