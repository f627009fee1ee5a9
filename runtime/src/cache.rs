//! On-disk cache of the compiled guest.
//!
//! Compiling the ~13 MiB guest takes seconds; loading a cached artifact takes
//! milliseconds. An artifact is keyed by the guest's sha256, the wasmtime version and
//! a hash of the engine's configuration, and stored beside a blake3 digest. A hit is
//! mapped, not read: `Module::deserialize_open_file` maps the 44 MB file and pages come
//! in as they are used: reading it into memory and wasmtime copying it again into
//! executable memory would cost ~100 ms, where what is left of the set-up is nearly
//! all reading the file for its digest (~25 ms for 44 MB).
//!
//! # What the cache protects against, and what it does not
//! `Module::deserialize` runs whatever machine code the artifact holds, so the cache
//! is only as trustworthy as its directory. It protects against **corruption** (a
//! truncated or bit-flipped artifact fails its digest and is recompiled), **other
//! local users** (a directory not owned by the current user, or writable by group or
//! others, is refused and the guest is compiled in memory instead; artifacts and
//! digests must be regular files owned by the current user), **symlink tricks** (files
//! are opened with `O_NOFOLLOW`; temporary files are created exclusively under random
//! names, so a planted link is never written through) and **swaps between check and
//! use** (the artifact is opened once, its digest checked by reading that open file,
//! and that same open file mapped: a rename over the path in between changes
//! neither). stpr never writes an artifact in place (new ones are renamed over old
//! ones, pruned ones unlinked), so a mapping stays what was hashed. It does **not**
//! protect against anyone who can write the directory or the files as the current
//! user (same uid, or root): they can replace artifact and digest together, since the
//! digest is not a signature, and they could change or truncate a mapped artifact in
//! place (a truncated mapping faults the process that uses it). Parent directories
//! are not checked. Set `cache_dir: None` (or point `STPR_CACHE_DIR` at a directory
//! only you can write) if that matters.

use std::fs::{self, OpenOptions};
use std::hash::{BuildHasher, Hash, Hasher};
use std::io::{self, Read, Write};
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use wasmtime::{Engine, Module};

/// Must match the `=` pin in runtime/Cargo.toml; part of every cache key.
const WASMTIME_VERSION: &str = "48.0.11";

/// Largest artifact read back (the real one is ~44 MB).
const MAX_ARTIFACT_BYTES: u64 = 512 << 20;

/// Artifacts kept per slot (engine configuration and flavour: the key's last part),
/// the most recently used first: each new guest build stores ~44 MB, which must not
/// pile up over upgrades, while a few builds side by side (two checkouts) keep theirs.
const KEPT_PER_SLOT: usize = 3;

/// Artifacts not used for this long are removed from any slot (see `prune`).
const UNUSED_FOR: std::time::Duration = std::time::Duration::from_secs(30 * 24 * 3600);

pub(crate) struct ArtifactCache {
    dir: PathBuf,
}

/// What a cache lookup found.
pub(crate) enum Lookup {
    Hit(Module),
    Miss,
    /// An entry existed but was not used; the reason.
    Refused(String),
}

/// The cache directory: `$STPR_CACHE_DIR`, else the user cache dir's `stpr/`
/// (`$XDG_CACHE_HOME/stpr` or `~/.cache/stpr` on Linux). It is only used if it is
/// owned by the current user and not writable by group or others.
pub fn default_cache_dir() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("STPR_CACHE_DIR") {
        return Some(PathBuf::from(dir));
    }
    dirs::cache_dir().map(|d| d.join("stpr"))
}

/// The key of a module compiled from the wasm whose sha256 is `wasm_sha256` (hex).
pub(crate) fn cache_key(engine: &Engine, wasm_sha256: &str, flavour: &str) -> String {
    // The first 16 bytes of the digest.
    let wasm_hash = wasm_sha256.get(..32).unwrap_or(wasm_sha256);
    // DefaultHasher::new() has fixed keys, so the value is stable between runs.
    let mut h = std::collections::hash_map::DefaultHasher::new();
    engine.precompile_compatibility_hash().hash(&mut h);
    flavour.hash(&mut h);
    format!(
        "guest-{wasm_hash}-wasmtime{WASMTIME_VERSION}-{:016x}",
        h.finish()
    )
}

fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

impl ArtifactCache {
    /// The cache in `dir`, created (mode 0700) if missing, if it is safe to trust:
    /// a real directory (not a symlink), owned by the current user, not writable by
    /// group or others. Otherwise why not.
    pub fn open(dir: &Path) -> Result<ArtifactCache, String> {
        if !dir.exists() {
            fs::DirBuilder::new()
                .recursive(true)
                .mode(0o700)
                .create(dir)
                .map_err(|e| format!("cannot create the cache directory {}: {e}", dir.display()))?;
        }
        let meta = fs::symlink_metadata(dir)
            .map_err(|e| format!("cannot inspect the cache directory {}: {e}", dir.display()))?;
        let refuse = |why: String| {
            Err(format!(
                "the cache directory {} is not used: {why}; the guest was compiled in memory",
                dir.display()
            ))
        };
        if meta.file_type().is_symlink() {
            return refuse("it is a symbolic link".into());
        }
        if !meta.is_dir() {
            return refuse("it is not a directory".into());
        }
        if meta.uid() != euid() {
            return refuse(format!(
                "it is owned by uid {}, not by the current user (uid {})",
                meta.uid(),
                euid()
            ));
        }
        if meta.mode() & 0o022 != 0 {
            // Not tightened here: whoever could write it may already have planted an
            // artifact. The user decides (empty it, then `chmod go-w`).
            return refuse(format!(
                "it is writable by group or others (mode {:o}; empty it and run `chmod go-w` on it, or set STPR_CACHE_DIR)",
                meta.mode() & 0o7777
            ));
        }
        Ok(ArtifactCache {
            dir: dir.to_path_buf(),
        })
    }

    fn paths(&self, key: &str) -> (PathBuf, PathBuf) {
        (
            self.dir.join(format!("{key}.cwasm")),
            self.dir.join(format!("{key}.blake3")),
        )
    }

    /// The cached module, if present and intact. A corrupt entry is deleted.
    pub fn load(&self, engine: &Engine, key: &str) -> Lookup {
        let (artifact, digest) = self.paths(key);
        let expected = match read_own_file(&digest, 256) {
            Ok(b) => String::from_utf8_lossy(&b).trim().to_owned(),
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Lookup::Miss,
            Err(e) => return Lookup::Refused(format!("{}: {e}", digest.display())),
        };
        // Opened once: the digest is checked on this open file, and this same file is
        // mapped (a rename over the path in between changes neither).
        let file = match open_own_file(&artifact, MAX_ARTIFACT_BYTES) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Lookup::Miss,
            Err(e) => return Lookup::Refused(format!("{}: {e}", artifact.display())),
        };
        let mut hasher = blake3::Hasher::new();
        if let Err(e) = hasher.update_reader(&file) {
            return Lookup::Refused(format!("{}: {e}", artifact.display()));
        }
        if hasher.finalize().to_hex().as_str() != expected {
            let _ = fs::remove_file(&artifact);
            let _ = fs::remove_file(&digest);
            return Lookup::Refused(format!(
                "{} did not match its digest (deleted)",
                artifact.display()
            ));
        }
        // SAFETY: this file was written by `Module::serialize` of an engine with the
        // same compatibility hash (it is in the key), its digest matched, the
        // directory and files belong to the current user, and stpr never writes an
        // artifact in place, so the mapping stays what was hashed (see the module docs
        // for what that does not cover).
        match unsafe { Module::deserialize_open_file(engine, file) } {
            Ok(m) => {
                // Used now: the last to be pruned from its slot.
                touch(&artifact);
                Lookup::Hit(m)
            }
            Err(e) => Lookup::Refused(format!("{}: {e:#}", artifact.display())),
        }
    }

    /// Stores an artifact; written to exclusive temporary files first so a reader never
    /// sees half and a planted symlink is never followed.
    pub fn store(&self, key: &str, bytes: &[u8]) -> Result<()> {
        let (artifact, digest) = self.paths(key);
        let tag = random_tag();
        let tmp_a = self.dir.join(format!(".{key}.cwasm.{tag}.tmp"));
        let tmp_d = self.dir.join(format!(".{key}.blake3.{tag}.tmp"));
        let written = write_new(&tmp_a, bytes)
            .and_then(|()| write_new(&tmp_d, blake3::hash(bytes).to_hex().as_bytes()))
            .and_then(|()| fs::rename(&tmp_a, &artifact))
            .and_then(|()| fs::rename(&tmp_d, &digest));
        if written.is_err() {
            let _ = fs::remove_file(&tmp_a);
            let _ = fs::remove_file(&tmp_d);
        } else {
            self.prune(key);
        }
        written.with_context(|| format!("writing {} into {}", key, self.dir.display()))
    }

    /// Removes all but the [`KEPT_PER_SLOT`] most recently used artifacts of `key`'s
    /// slot, and artifacts of any slot unused for [`UNUSED_FOR`] (a wasmtime upgrade or
    /// a changed limit moves to a new slot and leaves the old one's behind). "Used" is
    /// the modification time, which a hit refreshes. Only our own regular files are
    /// removed; anything unreadable is left alone.
    fn prune(&self, key: &str) {
        let Some((_, slot)) = key.rsplit_once('-') else {
            return;
        };
        let Ok(entries) = fs::read_dir(&self.dir) else {
            return;
        };
        let ours: Vec<(std::time::SystemTime, String)> = entries
            .filter_map(|e| {
                let e = e.ok()?;
                let name = e.file_name().into_string().ok()?;
                let k = name.strip_suffix(".cwasm")?;
                if k == key || !is_our_key(k) {
                    return None;
                }
                let meta = fs::symlink_metadata(e.path()).ok()?;
                (meta.is_file() && meta.uid() == euid())
                    .then(|| Some((meta.modified().ok()?, k.to_owned())))?
            })
            .collect();
        let now = std::time::SystemTime::now();
        let stale = |t: std::time::SystemTime| now.duration_since(t).is_ok_and(|a| a > UNUSED_FOR);
        let mut same_slot: Vec<&(std::time::SystemTime, String)> = ours
            .iter()
            .filter(|(_, k)| k.rsplit_once('-').is_some_and(|(_, s)| s == slot))
            .collect();
        // Newest first; `key` itself (just stored) is the newest and not listed.
        same_slot.sort_by(|a, b| b.0.cmp(&a.0).then_with(|| a.1.cmp(&b.1)));
        let surplus = same_slot.into_iter().skip(KEPT_PER_SLOT - 1);
        let unused = ours.iter().filter(|(t, _)| stale(*t));
        let mut gone: Vec<&str> = surplus.chain(unused).map(|(_, k)| k.as_str()).collect();
        gone.sort_unstable();
        gone.dedup();
        for old in gone {
            let (artifact, digest) = self.paths(old);
            let _ = fs::remove_file(artifact);
            let _ = fs::remove_file(digest);
        }
    }

    pub fn artifact_path(&self, key: &str) -> PathBuf {
        self.paths(key).0
    }
}

/// Is `k` a key [`cache_key`] makes (`guest-<32 hex>-wasmtime<version>-<16 hex>`)?
/// Pruning touches nothing else a user keeps in the directory.
fn is_our_key(k: &str) -> bool {
    let hex = |s: &str, n: usize| s.len() == n && s.bytes().all(|b| b.is_ascii_hexdigit());
    let mut parts = k.splitn(4, '-');
    matches!(
        (parts.next(), parts.next(), parts.next(), parts.next()),
        (Some("guest"), Some(w), Some(v), Some(c))
            if hex(w, 32) && v.starts_with("wasmtime") && hex(c, 16)
    )
}

/// A regular file of the current user's, read whole without following a symlink.
fn read_own_file(path: &Path, max: u64) -> io::Result<Vec<u8>> {
    let file = open_own_file(path, max)?;
    let mut bytes = Vec::new();
    (&file).take(max + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(io::Error::other(format!("grew over {max} bytes")));
    }
    Ok(bytes)
}

/// A regular file of the current user's of at most `max` bytes, opened for reading
/// without following a symlink.
fn open_own_file(path: &Path, max: u64) -> io::Result<fs::File> {
    let file = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| {
            if e.raw_os_error() == Some(libc::ELOOP) {
                io::Error::other("is a symbolic link (not followed)")
            } else {
                e
            }
        })?;
    let meta = file.metadata()?;
    if !meta.is_file() {
        return Err(io::Error::other("is not a regular file"));
    }
    if meta.uid() != euid() {
        return Err(io::Error::other(format!("is owned by uid {}", meta.uid())));
    }
    if meta.len() > max {
        return Err(io::Error::other(format!("is over {max} bytes")));
    }
    Ok(file)
}

/// Sets `path`'s modification time to now, not through a symlink (best effort).
fn touch(path: &Path) {
    let _ = OpenOptions::new()
        .write(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
        .and_then(|f| f.set_modified(std::time::SystemTime::now()));
}

/// Creates `path` (which must not exist: no symlink is followed) and writes `bytes`.
fn write_new(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut f = OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)?;
    f.write_all(bytes)?;
    f.sync_all()
}

/// An unpredictable name part: std's RandomState is seeded from the OS per process.
fn random_tag() -> String {
    static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let h = std::collections::hash_map::RandomState::new().hash_one((
        std::process::id(),
        n,
        std::time::SystemTime::now(),
    ));
    format!("{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn store_then_load_round_trips_and_leaves_no_temp_files() {
        let dir = tempfile::tempdir().unwrap();
        fs::set_permissions(dir.path(), fs::Permissions::from_mode(0o700)).unwrap();
        let cache = ArtifactCache::open(dir.path()).unwrap();
        cache.store("k", b"not a module").unwrap();
        let names: Vec<String> = fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
        assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
        let mode = fs::metadata(dir.path().join("k.cwasm")).unwrap().mode();
        assert_eq!(mode & 0o077, 0, "artifact readable by others: {mode:o}");
        // The digest matches, so the bytes reach deserialize, which refuses them.
        let engine = Engine::default();
        assert!(matches!(cache.load(&engine, "k"), Lookup::Refused(m) if !m.contains("digest")));
    }

    #[test]
    fn a_slot_keeps_its_most_recently_used_artifacts_and_others_are_untouched() {
        let dir = tempfile::tempdir().unwrap();
        fs::set_permissions(dir.path(), fs::Permissions::from_mode(0o700)).unwrap();
        let cache = ArtifactCache::open(dir.path()).unwrap();
        // Keys as `cache_key` makes them: guest, wasm digest, version, slot.
        let key = |w: u32, slot: u64| format!("guest-{w:032x}-wasmtime48.0.11-{slot:016x}");
        let other = key(0xffff, 2);
        cache.store(&other, b"x").unwrap();
        // Stored oldest first, each with an older time than the next.
        let keys: Vec<String> = (0..5).map(|i| key(i, 1)).collect();
        let aged = |path: PathBuf, secs_ago: u64| {
            let t = std::time::SystemTime::now() - std::time::Duration::from_secs(secs_ago);
            fs::File::options()
                .write(true)
                .open(path)
                .unwrap()
                .set_modified(t)
                .unwrap();
        };
        for (i, k) in keys.iter().enumerate() {
            cache.store(k, b"y").unwrap();
            aged(cache.artifact_path(k), 100 - 10 * i as u64);
        }
        let left = |k: &str| cache.artifact_path(k).exists();
        // The newest three of the slot remain (the fifth was stored last), with digests.
        assert_eq!(
            keys.iter().map(|k| left(k)).collect::<Vec<_>>(),
            [false, false, true, true, true]
        );
        assert!(dir.path().join(format!("{}.blake3", keys[2])).exists());
        assert!(!dir.path().join(format!("{}.blake3", keys[0])).exists());
        assert!(left(&other), "another slot's artifact was pruned");
        // A use refreshes: the oldest left, touched, outlives the next store.
        touch(&cache.artifact_path(&keys[2]));
        cache.store(&key(5, 1), b"z").unwrap();
        assert!(left(&keys[2]));
        assert!(
            !left(&keys[3]),
            "the least recently used one should have gone"
        );
        // Another slot's artifact unused for over 30 days goes at the next store; one
        // used 29 days ago stays, and so does a file that is not one of our keys.
        let (old, recent) = (key(0xa, 3), key(0xb, 4));
        cache.store(&old, b"o").unwrap();
        cache.store(&recent, b"r").unwrap();
        aged(cache.artifact_path(&old), 31 * 24 * 3600);
        aged(cache.artifact_path(&recent), 29 * 24 * 3600);
        let foreign = dir.path().join("mine.cwasm");
        fs::write(&foreign, b"a user's own file").unwrap();
        aged(foreign.clone(), 365 * 24 * 3600);
        cache.store(&key(6, 1), b"w").unwrap();
        assert!(!left(&old) && !dir.path().join(format!("{old}.blake3")).exists());
        assert!(left(&recent) && left(&other));
        assert!(
            foreign.exists(),
            "a file that is not a cache key was removed"
        );
        assert!(
            is_our_key(&key(1, 1)) && !is_our_key("mine") && !is_our_key("guest-1-wasmtime1-2")
        );
    }

    #[test]
    fn a_symlinked_cache_dir_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        fs::set_permissions(dir.path(), fs::Permissions::from_mode(0o700)).unwrap();
        let link = dir.path().join("link");
        let real = dir.path().join("real");
        fs::DirBuilder::new().mode(0o700).create(&real).unwrap();
        std::os::unix::fs::symlink(&real, &link).unwrap();
        let err = ArtifactCache::open(&link).err().unwrap();
        assert!(err.contains("symbolic link"), "{err}");
    }
}
