//! Work offsets and tool length as LinuxCNC keeps them: the nine coordinate systems
//! (#5221-#5389), G92/G52 (#5210-#5219), the stored G28/G30 positions (#5161-#5186), the tool
//! length offset (G43, G43.1, G49) and the tool table. Positions inside the interpreter stay
//! program coordinates (what the post writes, the controller applying the same offsets); an
//! offset change converts the position in force, so that it names the same machine point.

use std::collections::BTreeMap;

use crate::AXES;
use crate::diag::{Diagnostic, Span};
use crate::geometry::{Curve, Line, Vec3};
use crate::syntax::codes::{G28, G43_1, G43_2, G49, G92};

use super::state::{Effect, Interp};
use super::words::{AXIS_LETTERS, Words};
use super::{Feed, Move, Traced};

/// The first and last system parameter kept here.
pub const FIRST: usize = 5161;
pub const LAST: usize = 5389;
/// #5210: G92 offsets applied (1) or not (0).
const G92_ON: usize = 5210;
const G92_BASE: usize = 5211;
pub const G28_BASE: usize = 5161;
pub const G30_BASE: usize = 5181;

/// A LinuxCNC tool table (`.tbl`): each tool's offsets (X, Y, Z, mm as written).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ToolTable {
    pub tools: BTreeMap<u32, [f64; AXES]>,
    /// Each tool's words that the system parameters #5404-#5413 read: A B C U V W D I J Q
    /// (rotary and UVW offsets, diameter, front and back angle, orientation), as written.
    pub rest: BTreeMap<u32, [f64; 10]>,
}

impl ToolTable {
    /// Parses LinuxCNC's tool table format: one tool a line, `T<n> P<pocket> X.. Y.. Z.. D..
    /// ;comment`; words other than T X Y Z are read and ignored. Errors name the line.
    pub fn parse(src: &str) -> Result<ToolTable, Diagnostic> {
        let mut tools = BTreeMap::new();
        let mut rest = BTreeMap::new();
        let mut at = 0;
        for line in src.split_inclusive('\n') {
            let start = at;
            at += line.len();
            let text = line.split(';').next().unwrap_or("").trim_end();
            let mut tool = None;
            let mut off = [0.0; AXES];
            let mut more = [0.0; 10];
            let mut k = 0;
            let bytes = text.as_bytes();
            while k < bytes.len() {
                if bytes[k].is_ascii_whitespace() {
                    k += 1;
                    continue;
                }
                let w0 = k;
                while k < bytes.len() && !bytes[k].is_ascii_whitespace() {
                    k += 1;
                }
                let word = &text[w0..k];
                let span = Span::new(start + w0, start + k);
                let letter = word.as_bytes()[0].to_ascii_uppercase();
                let Some(Ok(v)) = word.get(1..).filter(|_| letter.is_ascii_alphabetic()).map(str::parse::<f64>) else {
                    return Err(Diagnostic::error(
                        span,
                        format!("tool table word '{word}' is not a letter and a number"),
                    )
                    .with_hint("LinuxCNC's format: T1 P1 Z12.5 D6 ;comment"));
                };
                match letter {
                    b'T' if v >= 0.0 && v.fract() == 0.0 => tool = Some(v as u32),
                    b'T' => return Err(Diagnostic::error(span, "tool number must be a whole number >= 0")),
                    b'X' => off[0] = v,
                    b'Y' => off[1] = v,
                    b'Z' => off[2] = v,
                    b'P' => {}
                    b'A' | b'B' | b'C' | b'U' | b'V' | b'W' | b'D' | b'I' | b'J' | b'Q' => {
                        let at = b"ABCUVWDIJQ".iter().position(|&c| c == letter).expect("one of them");
                        more[at] = v;
                    }
                    _ => {
                        return Err(Diagnostic::error(span, format!("unknown tool table word '{word}'"))
                            .with_hint("a line holds T P X Y Z A B C U V W D I J Q words"));
                    }
                }
            }
            match tool {
                Some(t) => {
                    tools.insert(t, off);
                    rest.insert(t, more);
                }
                None if text.trim().is_empty() => {}
                None => {
                    return Err(Diagnostic::error(
                        Span::new(start, start + text.len()),
                        "tool table line without a T word",
                    ));
                }
            }
        }
        Ok(ToolTable { tools, rest })
    }
}

/// The offsets in force and the parameters that hold them (mm).
#[derive(Clone, Debug)]
pub struct Offsets {
    /// #5161-#5389 (index n - FIRST).
    params: Vec<f64>,
    /// The coordinate system in force: 1 (G54) ... 9 (G59.3).
    pub system: usize,
    /// Its origin as applied: read from the parameters when another system is selected and set
    /// by G10 (an assignment to a parameter takes effect when its system is selected, as in
    /// LinuxCNC).
    pub(super) origin_now: [f64; AXES],
    /// The G92/G52 offset applied now (zero after G92.1 and G92.2).
    pub g92: [f64; AXES],
    /// The tool length offset in force.
    pub tool: [f64; AXES],
    /// Changed since the language last read the parameters.
    pub dirty: bool,
}

impl Default for Offsets {
    fn default() -> Self {
        Offsets {
            params: vec![0.0; LAST - FIRST + 1],
            system: 1,
            origin_now: [0.0; AXES],
            g92: [0.0; AXES],
            tool: [0.0; AXES],
            dirty: false,
        }
    }
}

impl Offsets {
    pub fn get(&self, n: usize) -> f64 {
        match n {
            5220 => self.system as f64,
            FIRST..=LAST => self.params[n - FIRST],
            _ => 0.0,
        }
    }

    pub fn set(&mut self, n: usize, v: f64) {
        if (FIRST..=LAST).contains(&n) && n != 5220 {
            self.params[n - FIRST] = v;
        }
    }

    /// The origin of coordinate system `k` (1..9).
    pub fn origin(&self, k: usize) -> [f64; AXES] {
        std::array::from_fn(|a| self.get(5221 + 20 * (k - 1) + a))
    }

    /// Machine = program + this.
    pub fn total(&self) -> [f64; AXES] {
        std::array::from_fn(|a| self.origin_now[a] + self.g92[a] + self.tool[a])
    }

    /// G54 ... G59.3: system `k` (1..9) in force, its origin read from the parameters.
    pub fn select(&mut self, k: usize) {
        self.system = k;
        self.origin_now = self.origin(k);
    }

    /// The rotation of coordinate system `k` (its R word), degrees.
    pub fn rotation(&self, k: usize) -> f64 {
        self.get(5221 + 20 * (k - 1) + 9)
    }

    pub fn set_origin(&mut self, k: usize, a: usize, v: f64) {
        self.set(5221 + 20 * (k - 1) + a, v);
        if k == self.system {
            self.origin_now[a] = v;
        }
        self.dirty = true;
    }

    /// G92 (`on`) or G52: the offset applied and kept in #5211-#5213.
    pub fn set_g92(&mut self, g92: [f64; AXES]) {
        self.g92 = g92;
        for (a, v) in g92.iter().enumerate() {
            self.set(G92_BASE + a, *v);
        }
        self.set(G92_ON, 1.0);
        self.dirty = true;
    }

    /// G92.1 (`keep` false: the parameters zeroed too) and G92.2 (`keep`).
    pub fn clear_g92(&mut self, keep: bool) {
        self.g92 = [0.0; AXES];
        if !keep {
            for a in 0..9 {
                self.set(G92_BASE + a, 0.0);
            }
        }
        self.set(G92_ON, 0.0);
        self.dirty = true;
    }

    /// G92.3: the offsets the parameters hold applied again.
    pub fn restore_g92(&mut self) {
        self.g92 = std::array::from_fn(|a| self.get(G92_BASE + a));
        self.set(G92_ON, 1.0);
        self.dirty = true;
    }

    pub fn stored(&self, base: usize) -> [f64; AXES] {
        std::array::from_fn(|a| self.get(base + a))
    }

    pub fn store(&mut self, base: usize, machine: [f64; AXES]) {
        for (a, v) in machine.iter().enumerate() {
            self.set(base + a, *v);
        }
        self.dirty = true;
    }
}

/// G54 -> 1 ... G59 -> 6, G59.1 -> 7 ... G59.3 -> 9 (codes times 10).
pub fn system_of(code: u32) -> usize {
    match code {
        540..=590 => ((code - 540) / 10 + 1) as usize,
        591..=593 => (code - 591 + 7) as usize,
        _ => 1,
    }
}

impl Interp<'_> {
    /// The machine position of the tool now (mm).
    /// #5401-#5413 of the tool M6 loaded, from the tool table: X Y Z A B C U V W offsets,
    /// diameter, front angle, back angle, orientation (zero without a table or an entry).
    pub(super) fn tool_parameters(&self) -> [f64; 13] {
        let mut p = [0.0; 13];
        let Some(table) = &self.tools else { return p };
        if let Some(off) = table.tools.get(&self.tool_loaded) {
            p[..AXES].copy_from_slice(off);
        }
        if let Some(more) = table.rest.get(&self.tool_loaded) {
            p[AXES..].copy_from_slice(more);
        }
        p
    }

    pub(super) fn machine_pos(&self) -> [f64; AXES] {
        let t = self.off.total();
        std::array::from_fn(|a| self.pos[a] + t[a])
    }

    /// Changes the offsets: the position in force is converted so that it names the same
    /// machine point; the drives' state the post predicts is given up (the next rapid is the
    /// controller's, the next section starts from rest).
    pub(super) fn shift(&mut self, change: impl FnOnce(&mut Offsets)) {
        let m = self.machine_pos();
        change(&mut self.off);
        let t = self.off.total();
        let before = self.pos;
        self.pos = std::array::from_fn(|a| m[a] - t[a]);
        if before != self.pos {
            self.machine_known = false;
        }
    }

    /// The value of axis word `l` in mm (current units), if given.
    fn mm(&self, w: &Words, l: u8) -> Option<f64> {
        w.get(l).map(|x| x.value * self.scale())
    }

    /// T selects, M6 loads, M61 Q sets the loaded tool; M3, M4, M5 the spindle's direction;
    /// M48-M51 the feed and speed overrides (M50/M51 P0 off, without P or with another on).
    pub(super) fn track_tools(&mut self, w: &Words) {
        let whole = |v: f64| v >= 0.0 && v.fract() == 0.0;
        if let Some(t) = w.get(b'T').filter(|t| whole(t.value)) {
            self.tool_selected = Some(t.value as u32);
        }
        if let Some(t) = self.tool_selected.filter(|_| w.has_m(&[6])) {
            self.tool_loaded = t;
        }
        if let Some(q) = w.get(b'Q').filter(|q| whole(q.value) && w.has_m(&[61])) {
            self.tool_loaded = q.value as u32;
        }
        for (m, _) in w.ms() {
            match m {
                3 | 4 => self.spindle = Some(m),
                5 => self.spindle = None,
                48 | 49 => self.overrides = [m == 48; 2],
                50 | 51 => self.overrides[(m - 50) as usize] = w.get(b'P').is_none_or(|p| p.value != 0.0),
                _ => {}
            }
        }
    }

    /// G43 [H], G43.1 (offsets from the axis words), G43.2 H (added), G49.
    pub(super) fn tool_length(&mut self, c: u32, span: Span, w: &Words) -> Result<(), Diagnostic> {
        let new = match c {
            G49 => [0.0; AXES],
            G43_1 => {
                let mut t = [0.0; AXES];
                for (a, &l) in AXIS_LETTERS.iter().enumerate() {
                    t[a] = self.mm(w, l).unwrap_or(0.0);
                }
                t
            }
            _ => {
                let tool = match w.get(b'H') {
                    Some(h) if h.value >= 0.0 && h.value.fract() == 0.0 => h.value as u32,
                    Some(h) => {
                        return Err(Diagnostic::error(h.span, "H word must be a tool number (a whole number >= 0)"));
                    }
                    None => self.tool_loaded,
                };
                let Some(table) = &self.tools else {
                    // Without a table the tool's length is not known: the program's Z
                    // positions are what they were, machine Z is not known.
                    if self.options.trace {
                        return Err(Diagnostic::error(
                            span,
                            format!(
                                "{} needs the tool table to know tool {tool}'s length",
                                crate::syntax::codes::g_name(c)
                            ),
                        )
                        .with_hint("give the profile a tool_table (LinuxCNC's .tbl format) with --machine"));
                    }
                    self.tool_unknown = true;
                    self.known[2] = false;
                    return Ok(());
                };
                let entry = if tool == 0 { Some([0.0; AXES]) } else { table.tools.get(&tool).copied() };
                let Some(entry) = entry else {
                    let at = w.get(b'H').map_or(span, |h| h.span);
                    return Err(Diagnostic::error(at, format!("tool {tool} is not in the tool table"))
                        .with_hint("add it to the profile's tool_table, or select a tool that is there"));
                };
                if c == G43_2 { std::array::from_fn(|a| self.off.tool[a] + entry[a]) } else { entry }
            }
        };
        self.tool_unknown = false;
        self.shift(|o| o.tool = new);
        Ok(())
    }

    /// G92 (the current point gets the given coordinates) and G52 (a local offset).
    pub(super) fn axis_offsets(&mut self, c: u32, span: Span, w: &Words) -> Result<(), Diagnostic> {
        if !w.axes() {
            return Err(Diagnostic::error(span, format!("{} without axis words", crate::syntax::codes::g_name(c))));
        }
        let mut g92 = self.off.g92;
        for (a, &l) in AXIS_LETTERS.iter().enumerate() {
            if let Some(v) = self.mm(w, l) {
                g92[a] = if c == G92 { self.pos[a] + self.off.g92[a] - v } else { v };
            }
        }
        self.shift(|o| o.set_g92(g92));
        for (a, &l) in AXIS_LETTERS.iter().enumerate() {
            if w.has(l) && !(a == 2 && self.tool_unknown) {
                self.known[a] = true;
            }
        }
        Ok(())
    }

    /// G10 L1/L10 (tool table), L2/L20 (coordinate system origins).
    pub(super) fn g10(&mut self, span: Span, w: &Words) -> Result<(), Diagnostic> {
        let l = match w.get(b'L') {
            Some(l) if [1.0, 2.0, 10.0, 20.0].contains(&l.value) => l.value as u32,
            Some(l) => {
                return Err(Diagnostic::error(l.span, format!("G10 L{} is not supported", l.value))
                    .with_hint("G10 takes L1, L10 (tool table), L2, L20 (coordinate systems)"));
            }
            None => return Err(Diagnostic::error(span, "G10 without an L word").with_hint("L1, L2, L10 or L20")),
        };
        let Some(p) = w.get(b'P') else {
            return Err(Diagnostic::error(span, format!("G10 L{l} without a P word")));
        };
        if p.value < 0.0 || p.value.fract() != 0.0 {
            return Err(Diagnostic::error(p.span, "P word of G10 must be a whole number >= 0"));
        }
        if l == 1 || l == 10 {
            let tool = p.value as u32;
            let Some(table) = &self.tools else {
                return Err(Diagnostic::error(
                    span,
                    format!("G10 L{l} writes the tool table, and the profile has none"),
                )
                .with_hint("give the profile a tool_table (LinuxCNC's .tbl format)"));
            };
            let mut entry = table.tools.get(&tool).copied().unwrap_or([0.0; AXES]);
            let origin = self.off.origin_now;
            for (a, &letter) in AXIS_LETTERS.iter().enumerate() {
                if let Some(v) = self.mm(w, letter) {
                    // L10: the offset that makes the current point read `v` with the tool.
                    entry[a] = if l == 1 { v } else { self.machine_pos()[a] - origin[a] - self.off.g92[a] - v };
                }
            }
            if let Some(t) = &mut self.tools {
                t.tools.insert(tool, entry);
            }
            return Ok(());
        }
        if p.value > 9.0 {
            return Err(Diagnostic::error(p.span, format!("G10 L{l} P{}: coordinate systems are P0 to P9", p.value)));
        }
        if let Some(r) = w.get(b'R').filter(|r| r.value != 0.0) {
            return Err(Diagnostic::error(r.span, "coordinate system rotation (G10 L2 R) is not supported")
                .with_hint("rotate the part in the CAM program instead"));
        }
        let k = if p.value == 0.0 { self.off.system } else { p.value as usize };
        let cur = self.off.origin_now;
        let mut origin = self.off.origin(k);
        for (a, &letter) in AXIS_LETTERS.iter().enumerate() {
            if let Some(v) = self.mm(w, letter) {
                origin[a] = if l == 2 { v } else { self.pos[a] + cur[a] - v };
            }
        }
        self.shift(|o| {
            for (a, v) in origin.iter().enumerate() {
                o.set_origin(k, a, *v);
            }
        });
        Ok(())
    }

    /// G28/G30: a rapid to the intermediate point the axis words give (if any), then to the
    /// stored position for those axes (all without words). The controller makes them (they pass
    /// through); the interpreter knows where they end.
    pub(super) fn home(&mut self, c: u32, w: &Words, _e: &mut Effect) -> Result<(), Diagnostic> {
        if let Some(r) = w.rotary() {
            return Err(Diagnostic::error(r.span, "rotary axis words with G28/G30 are not supported"));
        }
        let base = if c == G28 { G28_BASE } else { G30_BASE };
        let stored = self.off.stored(base);
        let via = self.target(w);
        let any = w.axes();
        let start = self.pos;
        self.trace_line(start, via, Feed::Rapid, w);
        self.pos = via;
        let t = self.off.total();
        let mut end = self.pos;
        for (a, &l) in AXIS_LETTERS.iter().enumerate() {
            if !any || w.has(l) {
                end[a] = stored[a] - t[a];
                if !(a == 2 && self.tool_unknown) {
                    self.known[a] = true;
                }
            }
        }
        self.trace_line(via, end, Feed::Rapid, w);
        self.pos = end;
        Ok(())
    }

    /// Records a straight move from `from` to `to` (program coordinates) for `expand`.
    pub(super) fn trace_line(&mut self, from: [f64; AXES], to: [f64; AXES], feed: Feed, w: &Words) {
        if !self.options.trace {
            return;
        }
        let (span, line) = (w.block_span(), w.block_line());
        let mv = Move { curve: Curve::Line(Line { p0: Vec3::from(from), p1: Vec3::from(to) }), feed, line, span };
        self.trace_move(&mv, AXIS_LETTERS.map(|l| w.has(l)));
    }

    /// Records a move (program coordinates) for `expand`, in machine coordinates; `named`: the
    /// axes its block names (written even where they do not move: a first positioning move).
    pub(super) fn trace_move(&mut self, mv: &Move, named: [bool; AXES]) {
        if !self.options.trace {
            return;
        }
        let t = Vec3::from(self.off.total());
        let mut mv = mv.clone();
        mv.curve = translated(&mv.curve, t);
        self.trace.push(Traced::Motion(mv, named));
    }
}

/// A curve moved by `d`.
pub(super) fn translated(c: &Curve, d: Vec3) -> Curve {
    match c {
        Curve::Line(l) => Curve::Line(Line { p0: l.p0 + d, p1: l.p1 + d }),
        Curve::Arc(a) => {
            let mut a = a.clone();
            let (u, v, _) = a.plane.axes();
            let da = [d.x, d.y, d.z];
            a.center = [a.center[0] + da[u], a.center[1] + da[v]];
            a.start += d;
            a.end += d;
            Curve::Arc(a)
        }
        Curve::Nurbs(n) => {
            let mut n = n.clone();
            for p in &mut n.points {
                *p += d;
            }
            Curve::Nurbs(n)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tool_tables() {
        let t = ToolTable::parse("T1 P1 Z12.5 D6 ;first\n\nT2 P2 X1 Z-3\n").unwrap();
        assert_eq!(t.tools[&1], [0.0, 0.0, 12.5]);
        assert_eq!(t.tools[&2], [1.0, 0.0, -3.0]);
        let e = ToolTable::parse("T1 P1\nT2 Zfoo\n").unwrap_err();
        assert_eq!((e.span.start, e.message.as_str()), (9, "tool table word 'Zfoo' is not a letter and a number"));
        assert!(ToolTable::parse("P1 Z2\n").is_err());
    }

    #[test]
    fn parameters() {
        let mut o = Offsets::default();
        o.set_origin(2, 0, 10.0);
        assert_eq!(o.get(5241), 10.0);
        o.select(2);
        o.set_g92([1.0, 0.0, 0.0]);
        assert_eq!(o.total(), [11.0, 0.0, 0.0]);
        o.clear_g92(true);
        assert_eq!((o.get(5211), o.get(5210)), (1.0, 0.0));
        o.restore_g92();
        assert_eq!(o.g92[0], 1.0);
        // An assignment takes effect when its system is selected.
        o.set(5241, 20.0);
        assert_eq!(o.total()[0], 11.0);
        o.select(2);
        assert_eq!(o.total()[0], 21.0);
        assert_eq!(system_of(593), 9);
        assert_eq!(system_of(550), 2);
    }
}
