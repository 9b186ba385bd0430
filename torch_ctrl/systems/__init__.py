"""Plants as pure, batched torch functions (leading population dimension P)."""
