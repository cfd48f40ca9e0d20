//! Replay of captured hardware logs against the twin (filled by its own issue).
