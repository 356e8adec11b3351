//! kneel-knee
