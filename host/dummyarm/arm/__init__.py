"""The arm model between capture and estimate: the sagittal plane S and the grasp path in it.

`frame`: Σ_S set at grasp time and the one function that turns robot TCP poses into the grasp path
(x, z, psi) in S; `path`: the grasp path types (`GraspPath`, `GraspPath3D`) and their CSV;
`pose`: the limb's kinematics in S, eqs. 29 and 30; `truth`: the dummy's sensed ground truth.
Capture writes the grasp path with it, estimate fits it; neither imports the other.
"""
