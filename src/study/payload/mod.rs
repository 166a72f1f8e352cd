//! What stored objects and checkpoints hold, and their byte encoding (postcard: fixed
//! little-endian floats, so equal values give equal bytes).

use super::fits::Fits;
use super::point::PointAnalysis;
use crate::engine::{Key, Store};
use crate::protocol::canonical::StateData;
use crate::protocol::relax::{self, Relaxation};
use crate::protocol::shear::{Sample, ShearProgress};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// Bump when the layout of [`Payload`] or of a checkpoint (`protocol::shear::ShearProgress`,
/// `protocol::relax::Progress`) changes. 3: states carry low parts of their positions,
/// shear samples the dissipative pressure (objects of format 2 still read, see [`old::v2`]).
/// 4: relaxations count their force evaluations (objects of format 3 read, see [`old::v3`]).
/// 5: shear stages count theirs, and shear checkpoints carry them and the RKC
/// controller's memory (format-4 objects and checkpoints read, see [`old::v4`]).
/// 6: relaxations log their jamming looks and the minimum a jammed one was brought to,
/// and relaxation checkpoints carry the log (format-5 objects and shear checkpoints read,
/// see [`old::v5`]). 7: analyses carry the decorrelation strain, the jackknife groups,
/// the lag-1 correlations and the finite-N delta z_1 (format-6 simulation objects read,
/// see [`old::v6`]; its analyses are recomputed). 8: relaxation checkpoints carry the peak
/// pressure since the last curve point (objects and shear checkpoints of format 7 have
/// this format's layout and read as they are). Shear checkpoints older than format 4, and
/// relaxation checkpoints older than format 8 (of relax stages of an earlier version, whose
/// keys are no longer asked for), are refused, and their stage starts over. 9: a relaxation
/// that reached its time limit unfinished keeps its progress there ([`Payload::Unfinished`],
/// a variant after the others: objects and shear checkpoints of formats 7 and 8 read as
/// they are).
pub const FORMAT: u32 = 9;

/// The result of a stage.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Payload {
    Init {
        state: StateData,
    },
    Shear {
        state: StateData,
        steps: u64,
        samples: Vec<Sample>,
        /// Force evaluations of the stage, stability estimates included (None: stored, or
        /// resumed from a checkpoint, before they were counted).
        force_evaluations: Option<u64>,
    },
    /// A relaxation's record (its final state is not kept: nothing downstream needs it).
    Relax(Box<Relaxation>),
    /// The analysis of one point.
    Point(Box<PointAnalysis>),
    /// The fits across the points.
    Fits(Box<Fits>),
    /// A relaxation that reached its time limit unfinished: its record, and its progress
    /// at the limit (state, curve, look log), from which a relax stage with a longer limit
    /// continues as one run with that limit from the start would have.
    Unfinished {
        record: Box<Relaxation>,
        resume: Box<relax::Progress>,
    },
}

impl Payload {
    /// The state a child stage starts from, taken out of the payload (None for a
    /// relaxation or an analysis, which have no state).
    pub fn into_state(self) -> Option<StateData> {
        match self {
            Payload::Init { state } | Payload::Shear { state, .. } => Some(state),
            _ => None,
        }
    }

    /// The relaxation record of a relax stage, finished or unfinished (None for other
    /// stages).
    pub fn relaxation(&self) -> Option<&Relaxation> {
        match self {
            Payload::Relax(r) | Payload::Unfinished { record: r, .. } => Some(r),
            _ => None,
        }
    }

    /// [`Payload::relaxation`], taken out of the payload.
    pub fn into_relaxation(self) -> Option<Relaxation> {
        match self {
            Payload::Relax(r) | Payload::Unfinished { record: r, .. } => Some(*r),
            _ => None,
        }
    }
}

/// The decoded payload of a stored stage; None when it is not stored.
///
/// Errors: the stored bytes pass their digest but do not decode.
pub fn load(store: &Store, key: &Key) -> Result<Option<Payload>> {
    match store.load(key) {
        Some((_, bytes)) => Ok(Some(decode_payload(&bytes)?)),
        None => Ok(None),
    }
}

mod old;

/// A stored object's payload, of this format, of formats 7 and 8 (the same layout less the
/// last variant) or of formats 2 to 6 (read through [`old`]).
///
/// Errors: bytes of another format or not a valid encoding.
pub fn decode_payload(bytes: &[u8]) -> Result<Payload> {
    match postcard::take_from_bytes::<u32>(bytes) {
        Ok((2, body)) => postcard::from_bytes::<old::v2::Payload>(body)
            .map_err(|e| Error::Corrupt(format!("undecodable payload of format 2: {e}")))?
            .upgrade(),
        Ok((3, body)) => postcard::from_bytes::<old::v3::Payload>(body)
            .map_err(|e| Error::Corrupt(format!("undecodable payload of format 3: {e}")))?
            .upgrade(),
        Ok((4, body)) => postcard::from_bytes::<old::v4::Payload>(body)
            .map_err(|e| Error::Corrupt(format!("undecodable payload of format 4: {e}")))?
            .upgrade(),
        Ok((5, body)) => postcard::from_bytes::<old::v5::Payload>(body)
            .map_err(|e| Error::Corrupt(format!("undecodable payload of format 5: {e}")))?
            .upgrade(),
        Ok((6, body)) => postcard::from_bytes::<old::v6::Payload>(body)
            .map_err(|e| Error::Corrupt(format!("undecodable payload of format 6: {e}")))?
            .upgrade(),
        Ok((f @ (7 | 8), body)) => postcard::from_bytes::<Payload>(body)
            .map_err(|e| Error::Corrupt(format!("undecodable payload of format {f}: {e}"))),
        _ => decode::<Payload>(bytes),
    }
}

/// A shear stage's checkpoint, of this format, of formats 5 to 8 (the same layout) or of format
/// 4 (no evaluation count, no controller: Heun's, whose evaluations before it are then
/// unknown).
///
/// Errors: bytes of another format or not a valid encoding.
pub fn decode_shear_checkpoint(bytes: &[u8]) -> Result<ShearProgress> {
    match postcard::take_from_bytes::<u32>(bytes) {
        Ok((4, body)) => {
            let old: old::v4::ShearProgress = postcard::from_bytes(body)
                .map_err(|e| Error::Corrupt(format!("undecodable checkpoint of format 4: {e}")))?;
            Ok(ShearProgress {
                done_steps: old.done_steps,
                state: old.state,
                samples: old.samples,
                force_evaluations: None,
                control: None,
            })
        }
        Ok((f @ (5..=8), body)) => {
            postcard::from_bytes(body).map_err(|e| Error::Corrupt(format!("undecodable checkpoint of format {f}: {e}")))
        }
        _ => decode::<ShearProgress>(bytes),
    }
}

/// A relax stage's checkpoint, of this format (older ones belong to relax stages of an
/// earlier version, whose keys are no longer asked for).
///
/// Errors: bytes of another format or not a valid encoding.
pub fn decode_relax_checkpoint(bytes: &[u8]) -> Result<relax::Progress> {
    decode::<relax::Progress>(bytes)
}

#[derive(Serialize, Deserialize)]
struct Framed<T> {
    format: u32,
    body: T,
}

/// The canonical bytes of a value (before compression; the digest is taken over these).
pub fn encode<T: Serialize>(body: &T) -> Vec<u8> {
    postcard::to_stdvec(&Framed { format: FORMAT, body }).expect("payloads serialize")
}

/// Errors: bytes of another format or not a valid encoding.
pub fn decode<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> Result<T> {
    let framed: Framed<T> =
        postcard::from_bytes(bytes).map_err(|e| Error::Corrupt(format!("undecodable payload: {e}")))?;
    // A format number far above any real one is damage, not a newer version.
    if framed.format > FORMAT && framed.format < 1000 {
        return Err(Error::Newer(format!(
            "payload format {} is newer than this jampipe's {FORMAT}: written by a newer version \
             (left in place; run that version, or give this one another --store)",
            framed.format
        )));
    }
    if framed.format != FORMAT {
        return Err(Error::Corrupt(format!(
            "payload format {} (this jampipe reads format {FORMAT})",
            framed.format
        )));
    }
    Ok(framed.body)
}

#[cfg(test)]
mod tests;
