"""Files in and out: capped reads, atomic writes, versioned artifacts, safe settings parsing."""
