//! kneel-ekf
