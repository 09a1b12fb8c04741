//! The request files of `examples/`, compiled in: the OpenAPI document's request examples and
//! the benchmark's cases, so that neither needs a working directory.

/// One request file.
#[derive(Debug, Clone, Copy)]
pub struct Example {
    /// Its file name under `examples/`.
    pub file: &'static str,
    /// What it asks, in a few words.
    pub summary: &'static str,
    /// Its JSON.
    pub json: &'static str,
}

macro_rules! example {
    ($file:literal, $summary:literal) => {
        Example {
            file: $file,
            summary: $summary,
            json: include_str!(concat!("../../examples/", $file)),
        }
    };
}

/// SolveRequests: the paper's cases first, then what goes beyond the paper.
pub const SOLVE: &[Example] = &[
    example!(
        "example1-time-energy.json",
        "Example 1 of the paper, α = β = 20"
    ),
    example!(
        "example1-energy.json",
        "Example 1, energy only (α = 20, β = 0)"
    ),
    example!("example1-time.json", "Example 1, time only (α = 0, β = 20)"),
    example!("example2-case1.json", "Example 2, case 1"),
    example!("example2-case2.json", "Example 2, case 2"),
    example!("example2-case3.json", "Example 2, case 3"),
    example!("example3-base.json", "Example 3 at α = β = 10"),
    example!(
        "beyond-obstacle.json",
        "Example 1 past an obstacle with a clearance"
    ),
    example!("beyond-moving-start.json", "A replan from a start at speed"),
    example!(
        "beyond-moving-obstacle.json",
        "An 8 m move past an obstacle coming head-on"
    ),
];

/// FleetRequests.
pub const FLEET: &[Example] = &[example!(
    "fleet-swap.json",
    "Eight robots swapping places across a circle of radius 5 m"
)];

/// SweepRequests.
pub const SWEEP: &[Example] = &[example!(
    "example3-sweep.json",
    "Example 3 of the paper: the 5 × 5 grid of weights"
)];

impl Example {
    /// The file name without `.json`: the example's key in the OpenAPI document.
    pub fn name(&self) -> &'static str {
        self.file.trim_end_matches(".json")
    }
}
