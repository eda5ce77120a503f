//! The PLC's link: a TCP proxy between crane-sim and the daemon (from
//! 127.0.0.2, the one writer), so the test can cut it as a cable would be.

use std::net::{IpAddr, SocketAddr};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crane_testkit::rig::connect_from;
use tokio::task::JoinHandle;

use crate::PLC;

/// One relayed connection: the task, and duplicates of both sockets (to reset them).
pub struct Relay {
    pub task: JoinHandle<()>,
    pub sockets: [std::net::TcpStream; 2],
}

#[derive(Default)]
pub struct ProxyState {
    pub relays: Vec<Relay>,
    /// Connections are reset at accept until then (the long kill).
    pub down_until: Option<Instant>,
    pub relayed: u64,
    pub refused: u64,
    /// When the last relayed connection came up.
    pub last_up: Option<Instant>,
}

pub struct Proxy {
    pub addr: SocketAddr,
    pub state: Arc<Mutex<ProxyState>>,
    pub accept: JoinHandle<()>,
}

pub fn dup(s: &tokio::net::TcpStream) -> std::net::TcpStream {
    use std::os::fd::AsFd;
    std::net::TcpStream::from(s.as_fd().try_clone_to_owned().unwrap())
}

/// Close with RST (SO_LINGER 0), as a cut cable or a rebooted switch looks to a peer.
pub fn reset(s: std::net::TcpStream) {
    let _ = socket2::SockRef::from(&s).set_linger(Some(Duration::ZERO));
    drop(s);
}

impl Proxy {
    pub async fn start(daemon: SocketAddr) -> Proxy {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let state = Arc::new(Mutex::new(ProxyState::default()));
        let st = state.clone();
        let accept = tokio::spawn(async move {
            loop {
                let Ok((mut client, _)) = listener.accept().await else {
                    continue;
                };
                let down = st
                    .lock()
                    .unwrap()
                    .down_until
                    .is_some_and(|u| Instant::now() < u);
                if down {
                    st.lock().unwrap().refused += 1;
                    reset(dup(&client));
                    continue;
                }
                let Ok(mut upstream) = connect_from(IpAddr::from(PLC), daemon).await else {
                    continue;
                };
                let _ = client.set_nodelay(true);
                let _ = upstream.set_nodelay(true);
                let sockets = [dup(&client), dup(&upstream)];
                let task = tokio::spawn(async move {
                    let _ = tokio::io::copy_bidirectional(&mut client, &mut upstream).await;
                });
                let mut s = st.lock().unwrap();
                s.relayed += 1;
                s.last_up = Some(Instant::now());
                s.relays.retain(|r| !r.task.is_finished());
                s.relays.push(Relay { task, sockets });
            }
        });
        Proxy {
            addr,
            state,
            accept,
        }
    }

    /// Reset every relayed connection; refuse new ones for `down`.
    pub fn kill(&self, down: Duration) -> usize {
        let mut s = self.state.lock().unwrap();
        if !down.is_zero() {
            s.down_until = Some(Instant::now() + down);
        }
        let relays = std::mem::take(&mut s.relays);
        let n = relays.iter().filter(|r| !r.task.is_finished()).count();
        for r in relays {
            r.task.abort();
            for sock in r.sockets {
                reset(sock);
            }
        }
        n
    }

    pub fn last_up(&self) -> Option<Instant> {
        self.state.lock().unwrap().last_up
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        self.accept.abort();
        self.kill(Duration::ZERO);
    }
}
