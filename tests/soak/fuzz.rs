//! (d): every frame of the fuzz corpus, replayed on side connections.

use std::net::{IpAddr, SocketAddr};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use crane_testkit::rig::connect_from;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

use crate::LOCAL;

/// Every kept input of the `frame` target, and those of `request` without their flag byte.
pub fn corpus_frames() -> Vec<Vec<u8>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus");
    let mut out = Vec::new();
    for (target, skip) in [("frame", 0), ("request", 1)] {
        let mut files: Vec<PathBuf> = std::fs::read_dir(root.join(target))
            .unwrap()
            .filter_map(Result::ok)
            .map(|e| e.path())
            .collect();
        files.sort();
        for p in files {
            let data = std::fs::read(&p).unwrap();
            if data.len() > skip {
                out.push(data[skip..].to_vec());
            }
        }
    }
    out
}

#[derive(Debug, Default)]
pub struct FuzzTally {
    pub passes: AtomicU64,
    pub frames: AtomicU64,
    pub answered: AtomicU64,
    pub closed_by_daemon: AtomicU64,
}

/// Each frame on a fresh connection from a reader's address: write it, read
/// what comes back for 50 ms (or until the daemon closes), close.
pub async fn fuzz(
    daemon: SocketAddr,
    frames: Vec<Vec<u8>>,
    t: Arc<FuzzTally>,
    stop: Arc<AtomicBool>,
) {
    let mut buf = vec![0u8; 512];
    while !stop.load(Ordering::Relaxed) {
        for fr in &frames {
            if stop.load(Ordering::Relaxed) {
                return;
            }
            if let Ok(mut s) = connect_from(IpAddr::from(LOCAL), daemon).await {
                if s.write_all(fr).await.is_ok() {
                    t.frames.fetch_add(1, Ordering::Relaxed);
                    let mut got = false;
                    loop {
                        match tokio::time::timeout(Duration::from_millis(50), s.read(&mut buf))
                            .await
                        {
                            Ok(Ok(0)) | Ok(Err(_)) => {
                                t.closed_by_daemon.fetch_add(1, Ordering::Relaxed);
                                break;
                            }
                            Ok(Ok(_)) => got = true,
                            Err(_) => break,
                        }
                    }
                    if got {
                        t.answered.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        t.passes.fetch_add(1, Ordering::Relaxed);
    }
}
