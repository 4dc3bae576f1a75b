//! The limits every phase of the compiler shares, and why a phase stopped: a leaf module, so that
//! the phases (policy, candidates, search) can all use it without using each other.

use std::time::Instant;

#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SearchStop {
    NodeLimit,
    /// The first phase went `SearchOptions::max_stall_nodes` nodes in a row without a better list.
    StallLimit,
    TimeLimit,
    /// The memory estimate of a phase passed `CompileOptions::max_memory`.
    MemoryLimit,
}

impl std::fmt::Display for SearchStop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SearchStop::NodeLimit => "node limit",
            SearchStop::StallLimit => "stall limit (nodes in a row without a better network)",
            SearchStop::TimeLimit => "time limit",
            SearchStop::MemoryLimit => "memory limit",
        })
    }
}

/// The limits the phases before the search share: the compile's deadline and its memory budget. A
/// phase calls [`Budget::check`] with the bytes it holds so far, at intervals of its own choosing.
#[derive(Clone, Copy, Debug)]
pub struct Budget {
    pub deadline: Option<Instant>,
    pub max_bytes: u64,
}

impl Budget {
    /// No deadline and no memory limit (for tests and benchmarks).
    pub fn unlimited() -> Budget {
        Budget {
            deadline: None,
            max_bytes: u64::MAX,
        }
    }

    /// Which limit `bytes` held now passes, if any.
    pub fn check(&self, bytes: u64) -> Result<(), SearchStop> {
        if bytes > self.max_bytes {
            Err(SearchStop::MemoryLimit)
        } else if self.deadline.is_some_and(|d| Instant::now() >= d) {
            Err(SearchStop::TimeLimit)
        } else {
            Ok(())
        }
    }
}
