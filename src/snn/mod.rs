//! The structured neural network (SNN) of the paper's section 3: one small back-propagation
//! network per speed interval between friction jump points. Knows nothing of G-code.

use serde::{Deserialize, Serialize};

/// A trained friction model of one axis, as stored in the profile's `[axes.A.friction]` table.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Snn {}
