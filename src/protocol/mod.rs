//! Protocol drivers: the loops that combine neighbours -> forces -> integrate -> observe.
//! They own no I/O: what they observe goes to a caller-supplied observer.

pub mod aqs;
pub mod shear;
