//! Protocol drivers: the loops that combine neighbours -> forces -> integrate -> observe.
//! They own no I/O: what they observe goes to a caller-supplied observer.

pub mod aqs;
pub mod shear;

/// Where a protocol run stands: steps done and planned, and the strain of its last observation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct At {
    pub step: u64,
    pub total_steps: u64,
    pub strain: f64,
}

impl At {
    pub fn done(&self) -> bool {
        self.step >= self.total_steps
    }
}
