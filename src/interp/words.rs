//! The index of one block's words, by letter and by modal group, so that the walk looks a
//! word up without scanning the block again.

use crate::AXES;

use crate::diag::Span;
use crate::syntax::codes::{self, G80, GGroup};
use crate::syntax::{Block, Word};

pub(super) const GROUPS: usize = GGroup::NurbsEnd as usize + 1;
/// The axis letters as the parser stores them (crate::AXIS_NAMES as bytes).
pub(super) const AXIS_LETTERS: [u8; AXES] = {
    let mut l = [0; AXES];
    let mut a = 0;
    while a < AXES {
        l[a] = crate::AXIS_NAMES[a] as u8;
        a += 1;
    }
    l
};

/// The words of one block, by letter and by modal group (indices into the block's words).
pub(super) struct Words<'b> {
    words: &'b [Word],
    span: Span,
    line: u32,
    letter: [u8; 26],
    g: [u8; GROUPS],
}

const NONE: u8 = u8::MAX;

impl<'b> Words<'b> {
    pub(super) fn new(b: &'b Block) -> Self {
        let mut w = Words { words: &b.words, span: b.span, line: b.line, letter: [NONE; 26], g: [NONE; GROUPS] };
        for (i, word) in b.words.iter().enumerate().take(usize::from(NONE)) {
            let i = i as u8;
            match word.letter {
                b'G' => {
                    if let Some((group, _)) = word.code().and_then(codes::g_code) {
                        // G80 beside another motion code: the other one is the block's motion.
                        let slot = &mut w.g[group as usize];
                        if *slot == NONE || word.code() != Some(G80) {
                            *slot = i;
                        }
                    }
                }
                b'M' => {}
                l if l.is_ascii_uppercase() => w.letter[(l - b'A') as usize] = i,
                _ => {}
            }
        }
        w
    }
    pub(super) fn get(&self, l: u8) -> Option<Word> {
        self.words.get(usize::from(self.letter[(l - b'A') as usize])).copied()
    }
    pub(super) fn block_span(&self) -> Span {
        self.span
    }
    pub(super) fn block_line(&self) -> u32 {
        self.line
    }
    pub(super) fn has(&self, l: u8) -> bool {
        self.letter[(l - b'A') as usize] != NONE
    }
    pub(super) fn g(&self, group: GGroup) -> Option<(u32, Span)> {
        self.words.get(usize::from(self.g[group as usize])).and_then(|w| w.code().map(|c| (c, w.span)))
    }
    /// The M words with their codes.
    pub(super) fn ms(&self) -> impl Iterator<Item = (u32, Word)> + '_ {
        self.words.iter().filter(|w| w.letter == b'M').map(|w| (w.code().unwrap_or(0) / 10, *w))
    }
    pub(super) fn has_m(&self, codes: &[u32]) -> bool {
        self.ms().any(|(c, _)| codes.contains(&c))
    }
    pub(super) fn axes(&self) -> bool {
        AXIS_LETTERS.iter().any(|&l| self.has(l))
    }
    /// The first rotary axis word (A, B, C).
    pub(super) fn rotary(&self) -> Option<Word> {
        [b'A', b'B', b'C'].iter().find_map(|&l| self.get(l))
    }
    /// Where a diagnostic about the block points when no G word is to blame: its first word
    /// but G and M.
    pub(super) fn first_span(&self) -> Span {
        self.words.iter().filter(|x| x.letter != b'G' && x.letter != b'M').map(|x| x.span).min().unwrap_or_default()
    }
    /// Where a diagnostic about the block's motion points: its motion G word, or else its
    /// first word but G and M (the motion mode came from an earlier block).
    pub(super) fn motion_span(&self) -> Span {
        self.g(GGroup::Motion).map_or_else(|| self.first_span(), |g| g.1)
    }
}

/// Word spans without allocating (a block has few words).
#[derive(Default)]
pub(super) struct Spans {
    spans: [Span; 24],
    n: usize,
}

impl Spans {
    pub(super) fn push(&mut self, s: Span) {
        if self.n < self.spans.len() {
            self.spans[self.n] = s;
            self.n += 1;
        }
    }
    pub(super) fn sorted(&mut self) -> &[Span] {
        let s = &mut self.spans[..self.n];
        s.sort_unstable();
        s
    }
}
