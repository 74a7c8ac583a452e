"""`make demo` placeholder-free entry point; filled in below."""
