//! Writes the baked asset: edits the original JSON value (never re-serialises a typed document),
//! appends the coefficient accessors and the extension, consolidates buffers, writes atomically.
