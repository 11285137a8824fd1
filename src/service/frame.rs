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
