"""The MuJoCo twin of the bench: the dummy and an LBR iiwa 7 R800 under Cartesian impedance control.

`mjcf` builds the scene from hardware/params.toml, `controller` is the impedance law of
eqs. 4-12, `motion` the identification path of eq. 3, `sensors` the potentiometer and encoder
models, `sim` runs the identification and records the true trajectories, `wiring` puts the
emulated devices on their wire paths and `bench` opens them with the host's links.
"""
