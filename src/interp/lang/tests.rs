//! The language end to end: a program in, its moves (end points) and messages out.

use super::super::{Item, Options, Rapids};
use crate::diag::render_all;

/// The program's moves as `G0 text` passes and `L x,y,z` / `A x,y,z` feed moves, its
/// comments, then its errors.
fn run_with(src: &str, subs: super::Resolver) -> String {
    // G0 as the controller's own (a pass), so that a rapid shows as its text.
    let options = Options { rapids: Rapids::Controller, ..Options::default() };
    let (t, d) = super::super::front_end(src, &options, subs);
    let mut out = String::new();
    for item in &t.items {
        match item {
            Item::Pass(p) => out.push_str(&format!("{}: {}\n", p.line, p.text)),
            Item::Event(_) => {}
            Item::Section(s) => {
                for m in &s.moves {
                    let e = m.curve.end_point();
                    let kind = if matches!(m.curve, crate::geometry::Curve::Arc(_)) { "A" } else { "L" };
                    out.push_str(&format!("{}: {kind} {},{},{}\n", m.line, e.x, e.y, e.z));
                }
                for i in &s.inline {
                    out.push_str(&format!("{}: inline {}\n", i.pass.line, i.pass.text));
                }
            }
        }
    }
    let errors: Vec<_> = d.into_iter().filter(|d| d.is_error()).collect();
    out.push_str(&render_all("t", src, &errors));
    out
}

fn check(src: &str, expected: &str) {
    let got = run_with(src, &|_| None);
    assert_eq!(got.trim_end(), expected.trim_end(), "\n{src}");
}

#[test]
fn parameters_and_expressions() {
    check(
        "#1 = 2\n#<len> = [#1 * 5]\nG0 X#1 Y[#<len> - 1]\nG1 X[#1 + #<len>] F[100 * 2]\nM2\n",
        "3: G0 X2 Y9\n4: L 12,9,0\n5: M2",
    );
}

#[test]
fn reads_before_writes() {
    // #1 is read as 1 by X and by #2 = on the line that sets it to 5.
    check("#1 = 1\n#1 = 5 #2 = #1 G0 X#1\nG0 Y#2 Z#1\nM2\n", "2: G0 X1\n3: G0 Y1 Z5\n4: M2");
}

#[test]
fn system_parameters() {
    check(
        "G21 G0 X1 Y2 Z3\nG0 X[#5420 + 1] Y#<_y> Z[#<_metric> + #5220]\nG20\nG0 X[#<_imperial> + 1]\nM2\n",
        "1: G21 G0 X1 Y2 Z3\n2: G0 X2 Y2 Z2\n3: G20\n4: G0 X2\n5: M2",
    );
}

#[test]
fn subroutines_with_arguments_and_values() {
    check(
        "#1 = 7\no100 sub\nG1 X#1 Y#2 F100\no100 endsub [#1 * 2]\nG0 X0 Y0\no100 call [3] [4]\nG0 X#1 Y#<_value>\nM2\n",
        "5: G0 X0 Y0\n3: L 3,4,0\n7: G0 X7 Y6\n8: M2",
    );
    check(
        "o<sq> sub\no1 if [#1 GT 0]\no<sq> return [#1 * #1]\no1 endif\no<sq> endsub\no<sq> call [3]\nG0 X#<_value> Y#<_value_returned>\no<sq> call [-1]\nG0 X#<_value> Y#<_value_returned>\nM2\n",
        "7: G0 X9 Y1\n9: G0 X0 Y0\n10: M2",
    );
}

#[test]
fn conditions() {
    let prog = |v: i32| {
        format!(
            "#1 = {v}\no1 if [#1 EQ 1]\nG0 X1\no1 elseif [#1 EQ 2]\nG0 X2\no1 elseif [#1 EQ 3]\nG0 X3\no1 else\nG0 X9\no1 endif\nM2\n"
        )
    };
    check(&prog(1), "3: G0 X1\n11: M2");
    check(&prog(2), "5: G0 X2\n11: M2");
    check(&prog(3), "7: G0 X3\n11: M2");
    check(&prog(4), "9: G0 X9\n11: M2");
    check("o1 if [0]\nG0 X1\no1 endif\nM2\n", "4: M2");
}

#[test]
fn loops_unrolled_with_their_lines() {
    check(
        "G0 X0 Y0\n#1 = 0\no1 while [#1 LT 3]\n#1 = [#1 + 1]\nG1 X#1 F100\no1 endwhile\nM2\n",
        "1: G0 X0 Y0\n5: L 1,0,0\n5: L 2,0,0\n5: L 3,0,0\n7: M2",
    );
    check(
        "G0 X0 Y0\no1 repeat [2]\nG91 G1 X1 F100\no1 endrepeat\nM2\n",
        "1: G0 X0 Y0\n3: G91\n3: L 1,0,0\n3: L 2,0,0\n3: G91\n5: M2",
    );
    check(
        "G0 X0 Y0\n#1 = 0\no1 do\n#1 = [#1 + 1]\nG1 X#1 F100\no1 while [#1 LT 2]\nM2\n",
        "1: G0 X0 Y0\n5: L 1,0,0\n5: L 2,0,0\n7: M2",
    );
    // A do runs once even when its condition is false.
    check("G0 X0 Y0\no1 do\nG1 X5 F100\no1 while [0]\nM2\n", "1: G0 X0 Y0\n3: L 5,0,0\n5: M2");
    check("o1 repeat [0]\nG0 X1\no1 endrepeat\nM2\n", "4: M2");
}

#[test]
fn break_and_continue() {
    check(
        "G0 X0 Y0\n#1 = 0\no1 while [1]\n#1 = [#1 + 1]\no2 if [#1 EQ 2]\no1 continue\no2 endif\no3 if [#1 GT 3]\no1 break\no3 endif\nG1 X#1 F100\no1 endwhile\nM2\n",
        "1: G0 X0 Y0\n11: L 1,0,0\n11: L 3,0,0\n13: M2",
    );
    check(
        "G0 X0 Y0\no1 repeat [5]\n#2 = [#2 + 1]\no2 if [#2 EQ 3]\no1 break\no2 endif\nG1 X#2 F100\no1 endrepeat\nG0 Y#2\nM2\n",
        "1: G0 X0 Y0\n7: L 1,0,0\n7: L 2,0,0\n9: G0 Y3\n10: M2",
    );
}

#[test]
fn messages() {
    check(
        "#1 = 2\n#<a> = 3\n(MSG, a #<a>)\n(DEBUG, a #<a> #1 #<nope> #2.5)\n(print,#1)\nM2\n",
        "3: (MSG, a #<a>)\n4: (DEBUG, a 3.000000 2.000000 ###### 0.000000.5)\n5: (print,2.000000)\n6: M2",
    );
}

#[test]
fn subroutine_files() {
    let subs = |name: &str| (name == "edge").then(|| "o<edge> sub\nG1 X#1 F100\no<edge> endsub\n".to_string());
    let got = run_with("G0 X0 Y0\no<edge> call [4]\no<edge> call [5]\nM2\n", &subs);
    assert_eq!(got.trim_end(), "1: G0 X0 Y0\n2: L 4,0,0\n3: L 5,0,0\n4: M2");
    let bad = |_: &str| Some("o<other> sub\no<other> endsub\n".to_string());
    let got = run_with("o<edge> call\nM2\n", &bad);
    assert!(got.contains("t:1:1: error: edge.ngc does not define o<edge> sub"), "{got}");
    let broken = |_: &str| Some("o<edge> sub\nG1 X[1 F100\no<edge> endsub\n".to_string());
    let got = run_with("G0 X0\no<edge> call\nM2\n", &broken);
    assert!(got.contains("t:2:1: error: edge.ngc:2:8: expected a binary operator"), "{got}");
}

#[test]
fn errors_are_located() {
    check(
        "G0 X[1/0]\nM2\n",
        "2: M2\nt:1:7: error: division by zero\n  = hint: the right-hand side of / and MOD must not be 0",
    );
    check(
        "G0 X#<nope>\nM2\n",
        "2: M2\nt:1:5: error: named parameter #<nope> is not defined\n  = hint: set it before reading it: #<nope> = ...",
    );
    check(
        "o9 call\nM2\n",
        "t:1:1: error: o9 call: no subroutine o9 is defined\n  = hint: define it with o9 sub ... o9 endsub",
    );
    check(
        "o1 while [1]\no1 endwhile\nM2\n",
        "t:2:1: error: o1 stopped after 1000000 loop iterations in all: the program may loop forever\n  = hint: the profile key `max_iterations` raises the bound",
    );
    check(
        "o1 sub\no1 call\no1 endsub\no1 call\nM2\n",
        "t:2:1: error: o1 call nested 100 deep: the program may recurse forever",
    );
    check("o1 if [1]\nG0 X1\nM2\n", "2: G0 X1\n3: M2");
    check("o1 if [0]\nG0 X1\nM2\n", "t:1:1: error: o1 if without its endif");
    check("o1 endsub\nM2\n", "t:1:1: error: endsub o1 without its sub");
    check("G1 X[1 +\nM2\n", "2: M2\nt:1:9: error: expected a value, found the end of the line");
    // A move's error points at the line that made it, inside a loop too.
    check(
        "o1 repeat [2]\nG1 X1\no1 endrepeat\nM2\n",
        "4: M2\nt:2:1: error: Cannot do G1 with zero feed rate\n  = hint: set the feed with an F word before the first feed move",
    );
}

#[test]
fn iteration_bound_from_the_options() {
    let src = "#1 = 0\no1 while [#1 LT 10]\n#1 = [#1 + 1]\no1 endwhile\nM2\n";
    let options = Options { max_iterations: Some(5), ..Options::default() };
    let (_, d) = super::super::front_end(src, &options, &|_| None);
    assert!(d.iter().any(|d| d.message.starts_with("o1 stopped after 5 loop iterations")), "{d:?}");
    let (_, d) = super::super::front_end(src, &Options::default(), &|_| None);
    assert!(d.is_empty(), "{d:?}");
}
