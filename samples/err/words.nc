; expect: 8:2: error: G has no number: 'O' is the letter O
; expect: 9:7: error: two X words on one line
; expect: 10:4: error: G0 and G1 on one line are both in the motion modal group
; expect: 11:7: error: E word with no M code that uses it
; expect: 12:6: error: number with an exponent after X1: exponents are not G-code
; expect: 13:7: error: Y word has no number (found the end of the line)
G21 G90
GOO Z5
G0 X1 X2
G0 G1 X3
G1 X4 E2 F100
G1 X1e3
G1 X5 Y
M30
