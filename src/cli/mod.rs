//! The commands of `ranc`, one module each: argument handling and printing
//! only. What a command computes lives in the library, where tests reach it.

pub mod check;
pub mod common;
pub mod compile;
pub mod export;
pub mod fmt;
pub mod gen;
pub mod learn;
pub mod simulate;
pub mod verify;
