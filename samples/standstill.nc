%
(standstill.nc: X stands for 80 s while Y cuts at 0.5 mm/s, in the Stribeck band, then X)
(takes off again: the drive holds its torque through the standstill, and the machine's)
(stop error would charge its integrator for all of it; the reshaper creeps X into its)
(end point so the take-off starts from the model's state)
G21 G90 G17 G94
G0 X0 Y0 Z0
G1 X10 F600
G1 Y40 F30
G1 X0 F600
M30
%
