//! Access decisions, pure: who may connect, who may write, and which
//! connection gives way when the server is full (readers never displace
//! the PLC).

use std::net::IpAddr;

use ipnet::IpNet;

/// The `clients` and `writers` lists of `[server]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AccessPolicy {
    clients: Vec<IpNet>,
    writers: Vec<IpNet>,
}

/// What a peer may do, decided once at accept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Not in `clients`: the connection is closed at once.
    Refused,
    /// May read; writes answer exception 01.
    ReadOnly,
    /// May read and write.
    ReadWrite,
}

impl AccessPolicy {
    #[must_use]
    pub fn new(clients: Vec<IpNet>, writers: Vec<IpNet>) -> Self {
        Self { clients, writers }
    }

    /// The access of a peer. An IPv4-mapped IPv6 peer (seen when listening on
    /// `[::]`) is judged by its IPv4 address, so `127.0.0.1` in the config
    /// matches `::ffff:127.0.0.1`.
    #[must_use]
    pub fn access(&self, peer: IpAddr) -> Access {
        let ip = peer.to_canonical();
        let listed = |nets: &[IpNet]| nets.iter().any(|n| n.contains(&ip));
        if !listed(&self.clients) {
            Access::Refused
        } else if listed(&self.writers) {
            Access::ReadWrite
        } else {
            Access::ReadOnly
        }
    }
}

/// One open connection as the admission rule sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot {
    pub id: u64,
    /// Time of the last answered request (or of accept), any monotonic unit.
    pub last_active: u64,
    /// The peer is in `writers` (the PLC).
    pub writer: bool,
}

/// What happens to a new connection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admission {
    /// There is room.
    Admit,
    /// Admit it and close this open connection.
    Displace(u64),
    /// Close the newcomer: a reader, and every slot is a writer's.
    Refuse,
}

/// Who gets in when the server is full (`open` = the connections open now).
///
/// - A **reader** (a peer that may only read) gets in while fewer than `max`
///   are open and readers hold fewer than `max - reserved_for_writers`
///   slots; otherwise it displaces the least recently active *reader*, and
///   if every slot is a writer's it is refused. So readers, however many and
///   however often they reconnect, only ever displace each other.
/// - A **writer** gets in while fewer than `max` are open (the reserve is
///   there for it); otherwise it displaces the least recently active reader,
///   or, if only writers are open, the least recently active writer: a
///   rebooted PLC always gets back in past its own half-open predecessor.
///   Several writers can therefore displace each other; list only the PLC(s)
///   in `writers`.
///
/// Ties go to the oldest id. `max` below 1 is treated as 1, and the reserve
/// is capped at `max - 1` so readers always have a slot.
#[must_use]
pub fn admission(
    open: &[Slot],
    writer: bool,
    max: usize,
    reserved_for_writers: usize,
) -> Admission {
    let max = max.max(1);
    let reader_slots = max - reserved_for_writers.min(max - 1);
    let lru = |writers: bool| {
        open.iter()
            .filter(|s| s.writer == writers)
            .min_by_key(|s| (s.last_active, s.id))
            .map(|s| Admission::Displace(s.id))
    };
    let readers = open.iter().filter(|s| !s.writer).count();
    if writer {
        if open.len() < max {
            Admission::Admit
        } else {
            lru(false).or_else(|| lru(true)).unwrap_or(Admission::Admit)
        }
    } else if open.len() < max && readers < reader_slots {
        Admission::Admit
    } else {
        lru(false).unwrap_or(Admission::Refuse)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nets(list: &[&str]) -> Vec<IpNet> {
        list.iter().map(|s| s.parse().unwrap()).collect()
    }

    #[test]
    fn clients_and_writers() {
        let p = AccessPolicy::new(
            nets(&["127.0.0.0/8", "10.0.0.5/32"]),
            nets(&["127.0.0.1/32"]),
        );
        assert_eq!(p.access("127.0.0.1".parse().unwrap()), Access::ReadWrite);
        assert_eq!(p.access("127.0.0.2".parse().unwrap()), Access::ReadOnly);
        assert_eq!(p.access("10.0.0.5".parse().unwrap()), Access::ReadOnly);
        assert_eq!(p.access("10.0.0.6".parse().unwrap()), Access::Refused);
        assert_eq!(p.access("::1".parse().unwrap()), Access::Refused);
    }

    #[test]
    fn a_writer_outside_clients_is_still_refused() {
        let p = AccessPolicy::new(nets(&["10.0.0.0/8"]), nets(&["192.168.0.1/32"]));
        assert_eq!(p.access("192.168.0.1".parse().unwrap()), Access::Refused);
    }

    #[test]
    fn ipv4_mapped_peers_match_ipv4_entries() {
        let p = AccessPolicy::new(nets(&["127.0.0.1/32"]), nets(&["127.0.0.1/32"]));
        assert_eq!(
            p.access("::ffff:127.0.0.1".parse().unwrap()),
            Access::ReadWrite
        );
    }

    #[test]
    fn any_client_default() {
        let p = AccessPolicy::new(nets(&["0.0.0.0/0", "::/0"]), nets(&["0.0.0.0/0", "::/0"]));
        assert_eq!(p.access("8.8.8.8".parse().unwrap()), Access::ReadWrite);
        assert_eq!(p.access("fe80::1".parse().unwrap()), Access::ReadWrite);
    }

    fn slots(list: &[(u64, u64, bool)]) -> Vec<Slot> {
        list.iter()
            .map(|&(id, last_active, writer)| Slot {
                id,
                last_active,
                writer,
            })
            .collect()
    }

    #[test]
    fn with_only_writers_the_least_recently_active_gives_way_when_full() {
        let w = |l: &[(u64, u64)]| slots(&l.iter().map(|&(i, t)| (i, t, true)).collect::<Vec<_>>());
        assert_eq!(admission(&[], true, 8, 1), Admission::Admit);
        assert_eq!(
            admission(&w(&[(1, 5), (2, 3)]), true, 3, 1),
            Admission::Admit
        );
        assert_eq!(
            admission(&w(&[(1, 5), (2, 3), (3, 9)]), true, 3, 1),
            Admission::Displace(2)
        );
        // ties go to the oldest connection
        assert_eq!(
            admission(&w(&[(4, 3), (2, 3)]), true, 2, 0),
            Admission::Displace(2)
        );
        // max 0 behaves as 1: the newcomer replaces the single connection
        assert_eq!(admission(&[], true, 0, 1), Admission::Admit);
        assert_eq!(admission(&w(&[(7, 1)]), true, 0, 1), Admission::Displace(7));
    }

    #[test]
    fn readers_never_displace_a_writer() {
        // PLC (1) idle for long; three readers fill the reader slots (4 - 1).
        let open = slots(&[(1, 0, true), (2, 50, false), (3, 40, false), (4, 60, false)]);
        assert_eq!(admission(&open, false, 4, 1), Admission::Displace(3));
        // Without a reserve, the same.
        assert_eq!(admission(&open, false, 4, 0), Admission::Displace(3));
        // Every slot a writer's: the reader is refused.
        let writers = slots(&[(1, 0, true), (2, 1, true)]);
        assert_eq!(admission(&writers, false, 2, 1), Admission::Refuse);
    }

    #[test]
    fn the_reserve_keeps_a_slot_free_for_a_writer() {
        // PLC away (rebooting); readers may take 3 of 4 slots.
        let readers = slots(&[(2, 50, false), (3, 40, false), (4, 60, false)]);
        assert_eq!(admission(&readers, false, 4, 1), Admission::Displace(3));
        assert_eq!(admission(&readers, false, 4, 0), Admission::Admit);
        // The PLC comes back: the free slot is its, nobody is closed.
        assert_eq!(admission(&readers, true, 4, 1), Admission::Admit);
        // Full of readers (reserve 0): the writer displaces the idlest reader.
        let full = slots(&[
            (2, 50, false),
            (3, 40, false),
            (4, 60, false),
            (5, 70, false),
        ]);
        assert_eq!(admission(&full, true, 4, 0), Admission::Displace(3));
        // A reserve of max or more still leaves readers one slot.
        assert_eq!(admission(&[], false, 2, 5), Admission::Admit);
        assert_eq!(
            admission(&slots(&[(1, 0, false)]), false, 2, 5),
            Admission::Displace(1)
        );
    }
}
