//! The format of a checkpoint file: a header naming the stage it belongs to, its step
//! count and the digest of its bytes, then the bytes, zstd-compressed. A checkpoint is
//! resumed only by its own stage, at the step count its file name says.

use super::key::Key;

/// The first bytes of a checkpoint file: the format, then the stage key (32 bytes), the
/// steps done (8, little-endian) and the SHA-256 of the uncompressed bytes (32).
const CHECKPOINT_MAGIC: &[u8; 8] = b"jpckpt01";
const CHECKPOINT_HEADER: usize = 8 + 32 + 8 + 32;

/// The bytes of a checkpoint of stage `key` at `done` steps, as the store writes them.
///
/// Errors: compression failed.
pub(super) fn frame(key: &Key, done: u64, bytes: &[u8], level: i32) -> std::io::Result<Vec<u8>> {
    let mut framed = CHECKPOINT_MAGIC.to_vec();
    framed.extend(key.0);
    framed.extend(done.to_le_bytes());
    framed.extend(Key::digest(bytes).0);
    framed.extend(zstd::encode_all(bytes, level)?);
    Ok(framed)
}

/// The checkpoint's bytes, if it is one of stage `key` at `done` steps and intact.
///
/// Errors: why it is not (another stage's, another step count, corrupt, old format).
pub(super) fn unframe(framed: &[u8], key: &Key, done: u64) -> Result<Vec<u8>, String> {
    if framed.len() < CHECKPOINT_HEADER || &framed[..8] != CHECKPOINT_MAGIC {
        return Err("not a checkpoint of this format".into());
    }
    if framed[8..40] != key.0 {
        return Err(format!(
            "it belongs to stage {}",
            Key(framed[8..40].try_into().expect("32 bytes")).short()
        ));
    }
    let steps = u64::from_le_bytes(framed[40..48].try_into().expect("8 bytes"));
    if steps != done {
        return Err(format!("it holds {steps} steps, its name says {done}"));
    }
    let bytes = zstd::decode_all(&framed[CHECKPOINT_HEADER..]).map_err(|e| format!("does not decompress: {e}"))?;
    if Key::digest(&bytes).0[..] != framed[48..CHECKPOINT_HEADER] {
        return Err("digest mismatch".into());
    }
    Ok(bytes)
}
