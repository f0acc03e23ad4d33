"""What the machines are: the vehicles' parameters (with their sources), the industrial arms of
example-robot-data, and the MJCF files MuJoCo simulates.

- :mod:`~flatloops.parameters.auv`: the paper's underwater vehicle (Eqs. 49-50);
- :mod:`~flatloops.parameters.rov`: the BlueROV2 Heavy, its thrusters and allocation matrix;
- :mod:`~flatloops.parameters.robots`: UR5 and Panda from example-robot-data;
- :mod:`~flatloops.parameters.mjcf`: where the MJCF models live.
"""
