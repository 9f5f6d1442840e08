//! Network data, MATPOWER import, Newton power flow, Kron reduction and events.
