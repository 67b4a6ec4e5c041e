//! What a session hands the server to write on its connection.

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outgoing {
    /// Write these bytes.
    Bytes(Vec<u8>),
    /// Write these bytes, then close the connection (a truncated package, an injected fault).
    BytesThenClose(Vec<u8>),
    /// Close the connection.
    Close,
}
