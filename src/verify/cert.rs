//! Certificates: a rank per state, and a checker that re-checks them in one
//! pass over the edges.
//!
//! **Invariant:** the checker shares nothing with the fixpoint but the
//! model's successor function. It evaluates every formula directly on each
//! state's digits and finds the firing behaviour with [`Ran::firing`].

use super::{Report, Verdict, NO_RANK};
use crate::model::Model;
use crate::ran::Ran;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub const CERT_FORMAT: &str = "ranc-cert/1";

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Certificate {
    pub format: String,
    pub spec: String,
    pub spec_hash: String,
    pub ran_hash: String,
    /// `strong`: every successor of a non-goal state has a smaller rank.
    /// `fair`: some successor has a smaller rank.
    pub verdict: String,
    pub n_valuations: u64,
    /// Indexed by valuation (the model's mixed-radix encoding); `null` for
    /// valuations outside the state space.
    pub ranks: Vec<Option<u32>>,
}

impl Certificate {
    /// The certificate of a passing report, or `None` for a failure.
    pub fn from_report(model: &Model, ran: &Ran, report: &Report) -> Option<Certificate> {
        if !report.verdict.is_pass() {
            return None;
        }
        Some(Certificate {
            format: CERT_FORMAT.to_string(),
            spec: model.name.clone(),
            spec_hash: model.spec_hash(),
            ran_hash: ran.hash(model),
            verdict: report.verdict.as_str().to_string(),
            n_valuations: model.n_valuations,
            ranks: report.ranks.iter().map(|&r| (r != NO_RANK).then_some(r)).collect(),
        })
    }
}

/// Why a certificate was rejected: the first offending valuation.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rejection {
    pub state: Option<u64>,
    pub reason: String,
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.state {
            Some(s) => write!(f, "state {s}: {}", self.reason),
            None => write!(f, "{}", self.reason),
        }
    }
}

/// Why a bounded check ended without an answer, or the rejection it found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CheckError {
    Rejected(Rejection),
    /// The deadline passed before every valuation was checked.
    TimeLimit,
}

/// Checks a certificate; on success returns the verdict it proves.
pub fn check(model: &Model, ran: &Ran, cert: &Certificate) -> Result<Verdict, Rejection> {
    match check_within(model, ran, cert, None) {
        Ok(v) => Ok(v),
        Err(CheckError::Rejected(r)) => Err(r),
        Err(CheckError::TimeLimit) => unreachable!("no deadline was given"),
    }
}

/// How many valuations are checked between two looks at the clock.
const CLOCK_STRIDE: u64 = 1 << 12;

/// Like [`check`], but gives up with [`CheckError::TimeLimit`] once `deadline` has passed.
pub fn check_within(
    model: &Model,
    ran: &Ran,
    cert: &Certificate,
    deadline: Option<std::time::Instant>,
) -> Result<Verdict, CheckError> {
    let whole = |reason: String| CheckError::Rejected(Rejection { state: None, reason });
    if cert.format != CERT_FORMAT {
        return Err(whole(format!("unsupported certificate format `{}`", cert.format)));
    }
    if cert.spec_hash != model.spec_hash() {
        return Err(whole("the certificate is for another spec (spec_hash differs)".into()));
    }
    if cert.ran_hash != ran.hash(model) {
        return Err(whole(
            "the certificate is for another network (ran_hash differs)".into(),
        ));
    }
    let strong = match cert.verdict.as_str() {
        "strong" => true,
        "fair" => false,
        v => return Err(whole(format!("unknown verdict `{v}` (expected `strong` or `fair`)"))),
    };
    if cert.n_valuations != model.n_valuations || cert.ranks.len() as u64 != model.n_valuations {
        return Err(whole(format!(
            "the certificate has {} ranks; the spec has {} valuations",
            cert.ranks.len(),
            model.n_valuations
        )));
    }
    let in_space = |t: u64| {
        let mut d = Vec::with_capacity(model.sensors.len());
        model.decode(t, &mut d);
        model.in_space(&d)
    };
    let failure = (0..model.n_valuations).into_par_iter().find_map_first(|s| {
        if s % CLOCK_STRIDE == 0 && deadline.is_some_and(|d| std::time::Instant::now() >= d) {
            return Some(CheckError::TimeLimit);
        }
        let fail = |reason: String| Some(CheckError::Rejected(Rejection { state: Some(s), reason }));
        let mut digits = Vec::with_capacity(model.sensors.len());
        model.decode(s, &mut digits);
        let rank = cert.ranks[s as usize];
        if !model.in_space(&digits) {
            return rank.and_then(|_| fail("has a rank but violates an invariant".into()));
        }
        let Some(rank) = rank else {
            // A partial network need not work outside its domain; states
            // the loop reaches from the domain are ranked, as the successor
            // check below demands.
            let required = ran.domain.as_ref().is_none_or(|d| d.eval(&digits));
            return if required {
                fail("is a state but has no rank".into())
            } else {
                None
            };
        };
        let is_goal = model.goal.eval(&digits);
        if is_goal {
            return if rank == 0 {
                None
            } else {
                fail(format!("is a goal state but has rank {rank}, not 0"))
            };
        }
        if rank == 0 {
            return fail("has rank 0 but is not a goal state".into());
        }
        let Some(b) = ran.firing(&digits) else {
            return fail("no behaviour is active".into());
        };
        let succ = model.action_successors(ran.behaviours[b].action, s, in_space);
        if succ.is_empty() {
            return fail(format!(
                "behaviour `{}` fires but its action has no successor",
                ran.behaviours[b].name
            ));
        }
        let ranks: Vec<Option<u32>> = succ.iter().map(|&t| cert.ranks[t as usize]).collect();
        if let Some(k) = ranks.iter().position(|r| r.is_none()) {
            return fail(format!("successor {} has no rank", succ[k]));
        }
        let ok = if strong {
            ranks.iter().all(|r| r.is_some_and(|r| r < rank))
        } else {
            ranks.iter().any(|r| r.is_some_and(|r| r < rank))
        };
        if ok {
            None
        } else if strong {
            fail(format!("rank {rank}, but a successor's rank is not smaller"))
        } else {
            fail(format!("rank {rank}, but no successor has a smaller rank"))
        }
    });
    match failure {
        Some(r) => Err(r),
        None => Ok(if strong { Verdict::Strong } else { Verdict::Fair }),
    }
}
