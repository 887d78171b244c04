//! The plant's liveness as the loop sees it: the watch's events, a dead or departed plant.

use crate::*;

impl ControllerLoop {
    /// Gives the loop the plant's liveness counters ([`runtime::liveness::PeerWatch`]).
    pub fn watch_plant(&mut self, events: Arc<PeerEvents>) {
        self.plant = Some(events);
    }

    /// True if the run ended because the plant died and no new plant came.
    pub fn plant_died(&self) -> bool {
        self.end == RunEnd::PlantDied
    }

    /// Why the loop stopped waiting for samples (`Done` while it has not).
    pub fn end(&self) -> RunEnd {
        self.end
    }

    /// Takes in the watch's counts: returns true if a plant left cleanly since the last call.
    /// A death starts the rejoin timeout; a replacement (the plant ended while a newer plant
    /// node was already alive: a restart, [`runtime::liveness`]) is only counted: it neither
    /// ends the run nor starts the rejoin timeout, whichever process removed the old node.
    /// Three relaxed atomic loads: no system call.
    pub(crate) fn sync_plant_events(&mut self) -> bool {
        let Some(ev) = &self.plant else {
            return false;
        };
        let deaths = ev.deaths.load(Ordering::Acquire);
        let leaves = ev.leaves.load(Ordering::Acquire);
        let replaced = ev.replaced.load(Ordering::Acquire);
        if deaths > self.deaths_seen {
            self.counters.plant_deaths += deaths - self.deaths_seen;
            self.deaths_seen = deaths;
            self.died_at = Some(now_ns());
        }
        if replaced > self.replaced_seen {
            self.counters.plant_replaced += replaced - self.replaced_seen;
            self.replaced_seen = replaced;
        }
        let left = leaves > self.leaves_seen;
        self.leaves_seen = leaves;
        left
    }

    /// Whether to stop waiting for samples: the plant left cleanly, or it died and no new
    /// plant came within the rejoin timeout, or (behind a bridge) it was silent for that long.
    /// A dead plant is waited for: a restarted one is a new session. A plant on this host is
    /// judged by the watch alone (its pidfd and the node registry): the publishers of the state
    /// service are not counted, since a restarted plant's start-up clean-up removes the dead
    /// plant's publisher before it opens its own. The end is latched: once this returned true
    /// it keeps returning true (the hybrid wake path asks twice: once while polling, once
    /// before blocking, and the watch's leave is taken in only once).
    pub(crate) fn plant_gone(&mut self) -> bool {
        if self.end != RunEnd::Done {
            return true;
        }
        // a plant behind a bridge: its leave is never seen in this host's registry
        let remote = self.plant.as_ref().is_some_and(|ev| !ev.peer_found_here());
        if remote
            && let Some(s) = &self.session
            && now_ns().saturating_sub(s.last_recv_ns) >= self.cfg.rejoin_timeout_ns
        {
            self.end = RunEnd::PlantSilent;
            return true;
        }
        if self.sync_plant_events() && self.died_at.is_none() {
            self.end = RunEnd::PlantLeft;
            return true;
        }
        if let Some(t) = self.died_at {
            if now_ns().saturating_sub(t) >= self.cfg.rejoin_timeout_ns {
                self.end = RunEnd::PlantDied;
                return true;
            }
            return false;
        }
        if remote && self.session.is_some() {
            // Silence alone ends it (above): the publishers on the state service here are the
            // bridge's, not the plant's. A tunnel that died leaves its publisher behind until
            // a new tunnel's node creation removes the dead node, and the new tunnel opens its
            // own publisher only once it has bridged again; counting publishers in that gap
            // took the plant as left and ended a controller the link was about to bring back.
            return false;
        }
        if self.plant.as_ref().is_some_and(|ev| ev.peer_found_here()) {
            // judged by the watch alone (above)
            return false;
        }
        let publishing = self.ports.peer_publishing();
        if publishing {
            self.peer_seen = true;
        }
        if self.peer_seen && !publishing {
            self.end = RunEnd::PlantLeft;
            return true;
        }
        false
    }

    /// Marks the plant as seen (call after `wait_for_peer` succeeded).
    pub fn peer_seen(&mut self) {
        self.peer_seen = true;
    }
}
