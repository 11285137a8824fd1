//! Length-prefixed protobuf frames between the server and its workers:
//! a little-endian u32 length, then the message.
use prost::Message;
use std::io::{Read, Write};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// Frames larger than this are refused (a corrupt length, not a message).
pub const MAX_FRAME: usize = 64 << 20;

fn too_large(len: usize) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::InvalidData,
        format!("frame of {len} bytes"),
    )
}

fn decode<M: Message + Default>(buf: &[u8]) -> std::io::Result<M> {
    M::decode(buf).map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
}

pub fn write_sync<M: Message>(w: &mut impl Write, m: &M) -> std::io::Result<()> {
    let body = m.encode_to_vec();
    w.write_all(&(body.len() as u32).to_le_bytes())?;
    w.write_all(&body)?;
    w.flush()
}

pub fn read_sync<M: Message + Default>(r: &mut impl Read) -> std::io::Result<M> {
    let mut len = [0u8; 4];
    r.read_exact(&mut len)?;
    let len = u32::from_le_bytes(len) as usize;
    if len > MAX_FRAME {
        return Err(too_large(len));
    }
    let mut buf = vec![0u8; len];
    r.read_exact(&mut buf)?;
    decode(&buf)
}

pub async fn write<M: Message>(w: &mut (impl AsyncWriteExt + Unpin), m: &M) -> std::io::Result<()> {
    let body = m.encode_to_vec();
    let mut buf = Vec::with_capacity(4 + body.len());
    buf.extend_from_slice(&(body.len() as u32).to_le_bytes());
    buf.extend_from_slice(&body);
    w.write_all(&buf).await?;
    w.flush().await
}

pub async fn read<M: Message + Default>(r: &mut (impl AsyncReadExt + Unpin)) -> std::io::Result<M> {
    let mut len = [0u8; 4];
    r.read_exact(&mut len).await?;
    let len = u32::from_le_bytes(len) as usize;
    if len > MAX_FRAME {
        return Err(too_large(len));
    }
    let mut buf = vec![0u8; len];
    r.read_exact(&mut buf).await?;
    decode(&buf)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::wpb;

    fn hello() -> wpb::Hello {
        wpb::Hello {
            worker: 3,
            pid: 4242,
        }
    }

    #[test]
    fn a_frame_is_its_little_endian_length_then_the_message() {
        let mut buf = Vec::new();
        write_sync(&mut buf, &hello()).unwrap();
        let body = hello().encode_to_vec();
        assert_eq!(&buf[..4], &(body.len() as u32).to_le_bytes());
        assert_eq!(&buf[4..], &body[..]);
        let back: wpb::Hello = read_sync(&mut &buf[..]).unwrap();
        assert_eq!(back, hello());
    }

    #[test]
    fn async_and_sync_frames_are_the_same_bytes() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        let mut a = Vec::new();
        rt.block_on(write(&mut a, &hello())).unwrap();
        let mut s = Vec::new();
        write_sync(&mut s, &hello()).unwrap();
        assert_eq!(a, s);
        let back: wpb::Hello = rt.block_on(read(&mut &a[..])).unwrap();
        assert_eq!(back, hello());
    }

    #[test]
    fn truncated_oversized_and_corrupt_frames_are_errors() {
        let mut buf = Vec::new();
        write_sync(&mut buf, &hello()).unwrap();
        let cut = &buf[..buf.len() - 1];
        let e = read_sync::<wpb::Hello>(&mut &cut[..]).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::UnexpectedEof);
        let huge = ((MAX_FRAME + 1) as u32).to_le_bytes();
        let e = read_sync::<wpb::Hello>(&mut &huge[..]).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        // A length of 2 with the bytes of an unterminated varint field.
        let bad = [2u8, 0, 0, 0, 0x08, 0xff];
        let e = read_sync::<wpb::Hello>(&mut &bad[..]).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
    }
}
