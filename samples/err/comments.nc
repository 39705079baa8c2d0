; expect: 4:1: error: comment not closed: '(' without ')' on this line
; expect: 5:21: error: nested comment: '(' inside a comment
G21 G90 G0 X0 Y0 Z0
(an unclosed comment swallows nothing
G1 X10 F100 (nested (comment) here)
G1 X20 F100 (fine)
M30
