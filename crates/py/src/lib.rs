//! kneel Python bindings (being written).
