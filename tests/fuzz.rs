//! Deterministic fuzzing of what jampipe reads: seeded mutations of a valid pipeline file,
//! a valid extended XYZ file and a stage manifest. Whatever the bytes, reading them gives
//! a value or a one-line error, never a panic.

use jampipe::study::{Graph, Pipeline};
use std::panic::{AssertUnwindSafe, catch_unwind};

const YAML: &str = "study: fuzz
model: [rd, cd]
dt: 0.2
mass: 1.0
grid:
  n: [64, 128]
  phi: [0.80, 0.83]
  gdot: [1.0e-3]
seeds: 2
shear:
  ladder: [1.0e-2]
  start_strain: 0.5
  equilibrate_strain: 0.2
  strain: 0.4
  snapshot_every: 0.1
  sample_every: 0.02
relax: {floor: 1.0e-12, fit_max: 1.0e-7, min_points: 5, time_limit: 1.0e5, stall_time: 1.0e4}
analysis: {phi_j: 0.8433, dz_max: 0.3, beta_window: 0.01}
numerics: {skin: 0.3, segment_steps: 1000}
";

/// A small deterministic generator (xorshift), so every run tries the same inputs.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Pieces that tend to break parsers: huge, tiny, odd and special numbers, nesting.
const PIECES: [&str; 16] = [
    "4611686018427387904",
    "1e308",
    "-1e308",
    "1e-300",
    "NaN",
    ".inf",
    "-0",
    "0",
    "[[[[",
    "{",
    ": ",
    "\n  ",
    "\u{0}",
    "1e99999",
    "18446744073709551615",
    "\"x\"",
];

fn mutate(text: &str, rng: &mut Rng) -> String {
    let mut b = text.as_bytes().to_vec();
    for _ in 0..1 + rng.below(3) {
        let at = rng.below(b.len());
        match rng.below(4) {
            0 => b[at] = (rng.next() & 0x7f) as u8,
            1 => {
                b.remove(at);
            }
            2 => b.splice(at..at, PIECES[rng.below(PIECES.len())].bytes()).for_each(drop),
            _ => {
                // Replace a number-looking token by a special piece.
                let end = (at..b.len())
                    .find(|&k| !b[k].is_ascii_digit() && b[k] != b'.')
                    .unwrap_or(b.len());
                b.splice(at..end, PIECES[rng.below(PIECES.len())].bytes())
                    .for_each(drop);
            }
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

/// Runs `f` on each mutation; a panic fails the test with the input that caused it.
fn fuzz(base: &str, seed: u64, count: usize, f: impl Fn(&str) -> Result<(), String>) {
    let mut rng = Rng(seed);
    for k in 0..count {
        let input = mutate(base, &mut rng);
        match catch_unwind(AssertUnwindSafe(|| f(&input))) {
            Ok(Ok(())) => {}
            Ok(Err(msg)) => assert!(
                !msg.trim().is_empty() && !msg.trim_end().contains('\n'),
                "input {k}: an error must be one line: {msg:?}\n{input}"
            ),
            Err(_) => panic!("input {k} panicked:\n{input}"),
        }
    }
}

#[test]
fn mutated_pipeline_files_never_panic() {
    std::panic::set_hook(Box::new(|_| {}));
    fuzz(YAML, 0x9e3779b97f4a7c15, 20_000, |text| {
        let p = Pipeline::parse(text, "fuzz.yaml").map_err(|e| e.to_string())?;
        // Whatever parses must also expand.
        let g = Graph::expand(&p);
        assert!(!g.stages.is_empty());
        Ok(())
    });
    let _ = std::panic::take_hook();
}

#[test]
fn mutated_xyz_files_never_panic() {
    let state = jampipe::physics::State::random(32, 0.6, 1).unwrap();
    let base = jampipe::io::xyz::to_string(&state);
    fuzz(&base, 0x2545f4914f6cdd1d, 10_000, |text| {
        jampipe::io::xyz::parse(text, "fuzz.xyz")
            .map(|_| ())
            .map_err(|e| e.to_string())
    });
    let moving = jampipe::io::xyz::to_string_with_velocities(&state, 1e-3);
    fuzz(&moving, 0x5851f42d4c957f2d, 10_000, |text| {
        jampipe::io::xyz::parse(text, "fuzz.xyz")
            .map(|_| ())
            .map_err(|e| e.to_string())
    });
}

#[test]
fn mutated_payloads_and_manifests_never_panic_and_are_never_used() {
    use jampipe::study::payload::{self, Payload};
    let state = jampipe::protocol::canonical::StateData::of(&jampipe::physics::State::random(16, 0.6, 1).unwrap());
    let bytes = payload::encode(&Payload::Init { state });
    let dir = tempfile::tempdir().unwrap();
    let store = jampipe::engine::Store::open(dir.path()).unwrap();
    let key = jampipe::engine::Key::digest(b"a stage");
    let object = dir.path().join("objects").join(&key.hex()[..2]).join(key.hex());
    let manifest = format!(
        "{{\"key\": \"{}\", \"kind\": \"init\", \"version\": 1, \"label\": \"x\", \"encoding\": \"\", \"params\": {{}}, \"parent\": null, \"digest\": \"{}\", \"payload_bytes\": 1, \"stored_bytes\": 1, \"particle_steps\": 0, \"jampipe_version\": \"\", \"git_commit\": \"\", \"host\": \"\", \"started\": \"\", \"finished\": \"\", \"wall_seconds\": 0.0, \"cpu_seconds\": 0.0, \"concurrent_stages\": 1}}",
        key.hex(),
        jampipe::engine::Key::digest(&bytes).hex()
    );
    let store_as = |payload: &[u8], manifest: &str| {
        std::fs::create_dir_all(&object).unwrap();
        std::fs::write(object.join("payload.zst"), zstd::encode_all(payload, 3).unwrap()).unwrap();
        std::fs::write(object.join("manifest.json"), manifest).unwrap();
    };
    let mut rng = Rng(0xda942042e4dd58b5);
    let (mut refused, mut decoded) = (0, 0);
    for k in 0..20_000 {
        let mut b = bytes.clone();
        for _ in 0..1 + rng.below(4) {
            let at = rng.below(b.len());
            b[at] = rng.next() as u8;
        }
        if rng.below(8) == 0 {
            b.truncate(rng.below(b.len()));
        }
        let r = catch_unwind(|| payload::decode::<Payload>(&b).map(|_| ()));
        assert!(r.is_ok(), "payload {k} panicked: {b:?}");
        // Stored under the original manifest, changed bytes are refused (set aside),
        // even those that decode (any 8 bytes decode to some float).
        if k % 20 == 0 && b != bytes {
            decoded += usize::from(matches!(r, Ok(Ok(()))));
            store_as(&b, &manifest);
            assert!(store.load(&key).is_none(), "mutated payload {k} was loaded");
            refused += 1;
        }
    }
    assert!(
        refused > 900 && decoded > 100,
        "{refused} refused, {decoded} of them decodable"
    );
    // A stored object whose manifest is mutated: loads its own bytes or is set aside,
    // never a panic, never other bytes.
    fuzz(&manifest, 0x94d049bb133111eb, 2_000, |text| {
        store_as(&bytes, text);
        if let Some((_, got)) = store.load(&key) {
            assert_eq!(got, bytes, "a mutated manifest gave other bytes");
        }
        let _ = store.manifest(&key);
        Ok(())
    });
}

#[test]
fn deep_nesting_and_long_lists_are_answered_not_ground_through() {
    let deep = format!("study: s\ngrid: {}{}\n", "[".repeat(100_000), "]".repeat(100_000));
    let e = Pipeline::parse(&deep, "deep.yaml").unwrap_err().to_string();
    assert!(e.starts_with("deep.yaml:2: brackets nested more than 64"), "{e}");
    // 100 000 seeds (the most a list may hold), the last repeating the first: the
    // duplicate is found (by sorting, not by comparing every pair) and named.
    let seeds: Vec<String> = (0..99_999).chain([0]).map(|s| s.to_string()).collect();
    let text = YAML.replace("seeds: 2", &format!("seeds: [{}]", seeds.join(", ")));
    let e = Pipeline::parse(&text, "seeds.yaml").unwrap_err().to_string();
    assert!(e.contains("seeds: 0 is listed twice"), "{e}");
}
