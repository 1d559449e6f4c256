//! Actuator and sensor noise: seeded ChaCha streams, or a recorded sequence replayed from CSV.
