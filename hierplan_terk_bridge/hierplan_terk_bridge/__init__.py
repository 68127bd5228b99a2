"""hierplan TeRK bridge: wheel speeds to Qwerk motor commands over ZeroC Ice, and a Qwerk emulator."""
