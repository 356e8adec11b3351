//! kneel-sim
