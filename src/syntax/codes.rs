//! The G and M codes of the dialect: modal group of each code and whether the front end
//! supports it, rejects it as a feature the CAM post must expand, or does not know it.

/// Modal groups of G codes (RS274/NGC numbering in the comments). Two codes of one group in
/// one block are an error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GGroup {
    /// 0: non-modal (G4, G10, G28, G30, G52, G53, G92...)
    NonModal,
    /// 1: motion
    Motion,
    /// 2: plane
    Plane,
    /// 3: distance mode
    Distance,
    /// 4: arc centre distance mode
    ArcDistance,
    /// 5: feed rate mode
    FeedMode,
    /// 6: units
    Units,
    /// 7: cutter radius compensation
    CutterComp,
    /// 8: tool length offset
    ToolLength,
    /// 10: canned cycle return mode
    ReturnMode,
    /// 12: coordinate system
    CoordSystem,
    /// 13: path control
    PathControl,
    /// 14: spindle speed mode
    SpindleMode,
    /// 15: lathe diameter/radius mode
    LatheDiameter,
    /// Fanuc polar coordinates G15/G16
    Polar,
    /// Fanuc coordinate rotation G68/G69
    Rotation,
    /// End of a LinuxCNC NURBS block (G5.3)
    NurbsEnd,
}

impl GGroup {
    pub fn name(self) -> &'static str {
        match self {
            GGroup::NonModal => "non-modal",
            GGroup::Motion => "motion",
            GGroup::Plane => "plane",
            GGroup::Distance => "distance mode",
            GGroup::ArcDistance => "arc distance mode",
            GGroup::FeedMode => "feed rate mode",
            GGroup::Units => "units",
            GGroup::CutterComp => "cutter compensation",
            GGroup::ToolLength => "tool length offset",
            GGroup::ReturnMode => "canned cycle return mode",
            GGroup::CoordSystem => "coordinate system",
            GGroup::PathControl => "path control",
            GGroup::SpindleMode => "spindle speed mode",
            GGroup::LatheDiameter => "lathe diameter mode",
            GGroup::Polar => "polar coordinates",
            GGroup::Rotation => "coordinate rotation",
            GGroup::NurbsEnd => "NURBS block end",
        }
    }
}

/// What the front end does with a code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Support {
    Supported,
    /// Known but rejected: the feature it names (the CAM post must expand it).
    Unsupported(&'static str),
}

/// The G codes the front end acts on, by name, as value times 10 (`Word::code`) like the
/// table of `g_code`: `G5_2` is G5.2 (52), not G52 (520).
pub const G0: u32 = 0;
pub const G1: u32 = 10;
pub const G2: u32 = 20;
pub const G3: u32 = 30;
pub const G4: u32 = 40;
pub const G5: u32 = 50;
pub const G5_1: u32 = 51;
pub const G5_2: u32 = 52;
pub const G6_2: u32 = 62;
/// Lathe radius mode (the default of its group).
pub const G8: u32 = 80;
pub const G10: u32 = 100;
/// Polar coordinates off (the default of its group).
pub const G15: u32 = 150;
pub const G17: u32 = 170;
pub const G18: u32 = 180;
pub const G20: u32 = 200;
pub const G28: u32 = 280;
pub const G28_1: u32 = 281;
pub const G30: u32 = 300;
pub const G30_1: u32 = 301;
pub const G40: u32 = 400;
pub const G43: u32 = 430;
pub const G43_1: u32 = 431;
pub const G43_2: u32 = 432;
pub const G49: u32 = 490;
pub const G52: u32 = 520;
pub const G53: u32 = 530;
pub const G54: u32 = 540;
pub const G64: u32 = 640;
/// Coordinate rotation off (the default of its group).
pub const G69: u32 = 690;
pub const G70: u32 = 700;
pub const G71: u32 = 710;
pub const G74: u32 = 740;
pub const G80: u32 = 800;
pub const G81: u32 = 810;
pub const G82: u32 = 820;
pub const G83: u32 = 830;
pub const G84: u32 = 840;
pub const G85: u32 = 850;
pub const G86: u32 = 860;
pub const G87: u32 = 870;
pub const G88: u32 = 880;
pub const G89: u32 = 890;
pub const G90_1: u32 = 901;
pub const G91: u32 = 910;
pub const G92: u32 = 920;
pub const G92_1: u32 = 921;
pub const G92_2: u32 = 922;
pub const G92_3: u32 = 923;
pub const G93: u32 = 930;
pub const G98: u32 = 980;
pub const G99: u32 = 990;

/// Modal group and support of a G code given as value times 10 (`Word::code`); `None` for a
/// code that is not in the dialect.
pub fn g_code(code: u32) -> Option<(GGroup, Support)> {
    use GGroup::*;
    use Support::*;
    let s = Supported;
    Some(match code {
        0 | 10 | 20 | 30 | 50 | 51 | 52 | 62 | 800 => (Motion, s),
        53 => (NurbsEnd, s),
        330 | 331 => (Motion, Unsupported("spindle-synchronized motion (threading)")),
        382..=385 | 310 => (Motion, Unsupported("probing")),
        740 | 810 | 820 | 830 | 840 | 850 | 860 | 870 | 880 | 890 => (Motion, s),
        730 => (Motion, Unsupported("chip-break peck drilling")),
        841 => (Motion, Unsupported("tapping cycles (spindle-synchronised)")),
        881 => (Motion, Unsupported("lathe cycles")),
        760 => (Motion, Unsupported("the threading cycle")),
        700 | 710 | 711 | 712 | 720 | 721 | 722 => (Motion, Unsupported("lathe cycles")),
        40 | 100 | 280 | 281 | 300 | 301 | 520 | 530 | 920 | 921 | 922 | 923 => (NonModal, s),
        170 | 180 | 190 => (Plane, s),
        171 | 181 | 191 => (Plane, Unsupported("the UVW planes")),
        900 | 910 => (Distance, s),
        901 | 911 => (ArcDistance, s),
        930 | 940 => (FeedMode, s),
        950 => (FeedMode, Unsupported("feed per revolution")),
        200 | 210 => (Units, s),
        400 => (CutterComp, s),
        410 | 411 | 420 | 421 => (CutterComp, Unsupported("cutter radius compensation")),
        430 | 431 | 432 | 490 => (ToolLength, s),
        980 | 990 => (ReturnMode, s),
        540 | 550 | 560 | 570 | 580 | 590 | 591 | 592 | 593 => (CoordSystem, s),
        610 | 611 | 640 => (PathControl, s),
        960 | 970 => (SpindleMode, s),
        80 => (LatheDiameter, s),
        70 => (LatheDiameter, Unsupported("lathe diameter mode")),
        150 => (Polar, s),
        160 => (Polar, Unsupported("polar coordinates")),
        690 => (Rotation, s),
        680 => (Rotation, Unsupported("coordinate rotation")),
        510 => (Rotation, Unsupported("scaling")),
        _ => return None,
    })
}

/// Modal group of an M code, for the one-per-group rule; `None` for codes outside the groups
/// (user codes and the rest pass through unchecked).
pub fn m_group(code: u32) -> Option<u8> {
    Some(match code {
        0 | 1 | 2 | 30 | 60 => 4,
        6 | 61 => 6,
        3..=5 => 7,
        7..=9 => 8,
        48..=53 => 9,
        _ => return None,
    })
}

/// Formats a G code (value times 10) as it is usually written: 1 -> "G1", 62 -> "G6.2".
pub fn g_name(code: u32) -> String {
    if code.is_multiple_of(10) { format!("G{}", code / 10) } else { format!("G{}.{}", code / 10, code % 10) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups() {
        assert_eq!(g_code(10), Some((GGroup::Motion, Support::Supported)));
        assert_eq!(g_code(62).map(|g| g.0), Some(GGroup::Motion));
        assert!(matches!(g_code(730), Some((_, Support::Unsupported(_)))));
        assert_eq!(g_code(1230), None);
        assert_eq!(g_name(62), "G6.2");
        assert_eq!(g_name(540), "G54");
    }

    #[test]
    fn named_codes_are_the_codes_they_name() {
        let named = [
            (G0, "G0"),
            (G1, "G1"),
            (G2, "G2"),
            (G3, "G3"),
            (G4, "G4"),
            (G5, "G5"),
            (G5_1, "G5.1"),
            (G5_2, "G5.2"),
            (G6_2, "G6.2"),
            (G8, "G8"),
            (G10, "G10"),
            (G15, "G15"),
            (G17, "G17"),
            (G18, "G18"),
            (G20, "G20"),
            (G28, "G28"),
            (G30, "G30"),
            (G40, "G40"),
            (G52, "G52"),
            (G53, "G53"),
            (G54, "G54"),
            (G64, "G64"),
            (G69, "G69"),
            (G70, "G70"),
            (G71, "G71"),
            (G80, "G80"),
            (G90_1, "G90.1"),
            (G91, "G91"),
            (G92, "G92"),
            (G92_1, "G92.1"),
            (G92_2, "G92.2"),
            (G92_3, "G92.3"),
            (G93, "G93"),
        ];
        for (code, name) in named {
            assert_eq!(g_name(code), name);
            assert!(g_code(code).is_some(), "{name} is not in the table");
        }
    }
}
