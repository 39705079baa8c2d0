%
(cure-dwells.nc: a dispenser's two beads, each left two minutes to cure with the drives)
(holding: through a standstill that long the integrators charge with the fraction of a)
(micron each axis stands off its command, unless the standstill is crept into)
G21 G90 G17 G94
G0 X0 Y0 Z5
G1 Z-1 F300
G1 X20 Y10 F1200
G4 P120
G1 X35 Y-5
G4 P120
G1 X10 Y0 F600
G0 Z5
M30
%
