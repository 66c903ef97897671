//! Helpers shared by integration tests.

/// Independent: does the trimmed segment meet the closed ball? (The audit oracle.)
pub use datagen::quadratic::blocked_by as blocked_by_quadratic;
