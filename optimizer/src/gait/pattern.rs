//! The gait pattern (in progress).
