//! The dense writer (SPEC.md "The dense output"): passthrough blocks verbatim and in order,
//! each motion section as `G93`, one `G1` per period, then `G94` and the feed in force.
