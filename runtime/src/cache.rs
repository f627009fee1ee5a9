//! On-disk cache of the compiled guest.
//!
//! Compiling the ~13 MiB guest takes seconds; loading a cached artifact takes
//! milliseconds. An artifact is keyed by the guest's sha256, the wasmtime version and
//! a hash of the engine's configuration, and stored beside a blake3 digest that is
//! checked before every load: `Module::deserialize` trusts its input completely, and a
//! flipped byte in an artifact has been seen to be accepted.

use std::fs;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use sha2::{Digest, Sha256};
use wasmtime::{Engine, Module};

/// Must match the `=` pin in runtime/Cargo.toml; part of every cache key.
const WASMTIME_VERSION: &str = "48.0.11";

pub(crate) struct ArtifactCache {
    dir: PathBuf,
}

/// The cache directory: `$STPR_CACHE_DIR`, else the user cache dir's `stpr/`.
pub fn default_cache_dir() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("STPR_CACHE_DIR") {
        return Some(PathBuf::from(dir));
    }
    dirs::cache_dir().map(|d| d.join("stpr"))
}

pub(crate) fn cache_key(engine: &Engine, wasm: &[u8], flavour: &str) -> String {
    let wasm_hash = hex::encode(&Sha256::digest(wasm)[..16]);
    // DefaultHasher::new() has fixed keys, so the value is stable between runs.
    let mut h = std::collections::hash_map::DefaultHasher::new();
    engine.precompile_compatibility_hash().hash(&mut h);
    flavour.hash(&mut h);
    format!(
        "guest-{wasm_hash}-wasmtime{WASMTIME_VERSION}-{:016x}",
        h.finish()
    )
}

impl ArtifactCache {
    pub fn new(dir: &Path) -> ArtifactCache {
        ArtifactCache {
            dir: dir.to_path_buf(),
        }
    }

    fn paths(&self, key: &str) -> (PathBuf, PathBuf) {
        (
            self.dir.join(format!("{key}.cwasm")),
            self.dir.join(format!("{key}.blake3")),
        )
    }

    /// The cached module, if present and intact. A corrupt entry is deleted.
    pub fn load(&self, engine: &Engine, key: &str) -> Option<Module> {
        let (artifact, digest) = self.paths(key);
        let expected = fs::read_to_string(&digest).ok()?;
        let mut hasher = blake3::Hasher::new();
        hasher.update_mmap(&artifact).ok()?;
        if hasher.finalize().to_hex().as_str() != expected.trim() {
            let _ = fs::remove_file(&artifact);
            let _ = fs::remove_file(&digest);
            return None;
        }
        // SAFETY: the file was written by `Module::serialize` of an engine with the same
        // compatibility hash (it is in the key) and its digest matched just above. The
        // cache is the user's own directory: the check is against corruption, not
        // against someone who can write there (they could rewrite the digest too).
        unsafe { Module::deserialize_file(engine, &artifact) }.ok()
    }

    /// Stores an artifact; written to temporary names first so a reader never sees half.
    pub fn store(&self, key: &str, bytes: &[u8]) -> Result<()> {
        fs::create_dir_all(&self.dir)
            .with_context(|| format!("creating the cache directory {}", self.dir.display()))?;
        let (artifact, digest) = self.paths(key);
        // Unique per writer (process and call), so racing writers never share a temp file.
        static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let tag = format!("tmp{}-{n}", std::process::id());
        let tmp_a = artifact.with_extension(format!("cwasm.{tag}"));
        let tmp_d = digest.with_extension(format!("blake3.{tag}"));
        fs::write(&tmp_a, bytes).with_context(|| format!("writing {}", tmp_a.display()))?;
        fs::write(&tmp_d, blake3::hash(bytes).to_hex().as_str())?;
        fs::rename(&tmp_a, &artifact)?;
        fs::rename(&tmp_d, &digest)?;
        Ok(())
    }

    pub fn artifact_path(&self, key: &str) -> PathBuf {
        self.paths(key).0
    }
}
