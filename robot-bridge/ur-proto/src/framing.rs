//! Splitting a byte stream into frames, with a bound on what is buffered.
//!
//! The binary codecs each say, from the first bytes of a frame, how long the frame is (`rtde::frame_len`,
//! `primary::frame_len`); [`FrameBuffer`] collects socket reads until a whole frame is there. A length above the
//! codec's own bound is an error before anything is allocated for it, and the buffer never holds more than its
//! capacity.

/// Bytes arrived faster than frames could be taken, or a frame announced more than the buffer may hold.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the receive buffer would hold {wanted} bytes, more than its bound of {capacity}")]
pub struct Overflow {
    pub wanted: usize,
    pub capacity: usize,
}

/// Collects a stream's bytes and hands out whole frames.
#[derive(Debug)]
pub struct FrameBuffer {
    buf: Vec<u8>,
    capacity: usize,
}

impl FrameBuffer {
    /// A buffer that never holds more than `capacity` bytes.
    pub fn new(capacity: usize) -> FrameBuffer {
        FrameBuffer { buf: Vec::new(), capacity }
    }

    /// Appends bytes read from the stream.
    pub fn push(&mut self, bytes: &[u8]) -> Result<(), Overflow> {
        let wanted = self.buf.len() + bytes.len();
        if wanted > self.capacity {
            return Err(Overflow { wanted, capacity: self.capacity });
        }
        self.buf.extend_from_slice(bytes);
        Ok(())
    }

    /// How many bytes wait for the rest of their frame.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Whether a whole frame is there, without taking it.
    pub fn has_frame<E>(&self, frame_len: impl Fn(&[u8]) -> Result<Option<usize>, E>) -> Result<bool, E> {
        Ok(frame_len(&self.buf)?.is_some_and(|len| self.buf.len() >= len))
    }

    /// The next whole frame, if one is there. `frame_len` reads a frame's total length from its first bytes
    /// (`Ok(None)`: not enough bytes to tell yet); its error is passed on, and the stream cannot be resynchronised
    /// after one.
    pub fn next_frame<E>(&mut self, frame_len: impl Fn(&[u8]) -> Result<Option<usize>, E>) -> Result<Option<Vec<u8>>, E>
    where
        E: From<Overflow>,
    {
        let Some(len) = frame_len(&self.buf)? else { return Ok(None) };
        if len > self.capacity {
            return Err(Overflow { wanted: len, capacity: self.capacity }.into());
        }
        if self.buf.len() < len {
            return Ok(None);
        }
        let rest = self.buf.split_off(len);
        Ok(Some(std::mem::replace(&mut self.buf, rest)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq)]
    enum E {
        Overflow,
    }
    impl From<Overflow> for E {
        fn from(_: Overflow) -> E {
            E::Overflow
        }
    }

    /// A toy framing: the first byte is the total length.
    fn len(buf: &[u8]) -> Result<Option<usize>, E> {
        Ok(buf.first().map(|&b| usize::from(b)))
    }

    #[test]
    fn frames_come_out_whole_and_in_order() {
        let mut f = FrameBuffer::new(16);
        f.push(&[3, 1]).unwrap();
        assert_eq!(f.next_frame(len), Ok(None));
        f.push(&[2, 4, 9]).unwrap();
        assert_eq!(f.next_frame(len), Ok(Some(vec![3, 1, 2])));
        assert_eq!(f.next_frame(len), Ok(None));
        assert_eq!(f.pending(), 2);
    }

    #[test]
    fn nothing_beyond_the_capacity_is_held() {
        let mut f = FrameBuffer::new(4);
        assert!(f.push(&[0; 5]).is_err());
        f.push(&[200]).unwrap();
        assert_eq!(f.next_frame(len), Err(E::Overflow));
    }
}
