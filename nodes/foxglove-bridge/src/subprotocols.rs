//! Every Foxglove-protocol client: the Foxglove SDK's server speaks the WebSocket subprotocol
//! `foxglove.sdk.v1` (and `v1.1`); `@foxglove/ws-protocol`'s client, older Foxglove Studio and
//! Lichtblick ask for `foxglove.websocket.v1`, the same protocol under its earlier name. This
//! front end takes the connections on the public port, renames the subprotocol in the
//! handshake (both ways) where the client asks for the old name, and then passes the bytes
//! through unchanged to the SDK's server on a loopback port. A handshake it refuses gets an
//! HTTP 400 that says why, and the reason is logged.
use std::net::SocketAddr;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};

/// What the SDK's server speaks.
pub const SDK: [&str; 2] = ["foxglove.sdk.v1.1", "foxglove.sdk.v1"];
/// The protocol's earlier name, which older clients ask for.
pub const LEGACY: &str = "foxglove.websocket.v1";
/// An HTTP request or response head longer than this is not a WebSocket handshake.
const MAX_HEAD: usize = 16 * 1024;

/// What a handshake request becomes.
#[derive(Debug, PartialEq, Eq)]
pub enum Handshake {
    /// Passed on as it is.
    AsIs,
    /// The client asked for `foxglove.websocket.v1`: the request says `foxglove.sdk.v1`
    /// instead, and the response must say `foxglove.websocket.v1` back.
    Renamed(Vec<u8>),
    /// Refused, with the reason.
    Refused(String),
}

/// The subprotocols a request head offers (`Sec-WebSocket-Protocol`, possibly repeated).
fn offered(head: &str) -> Vec<String> {
    head.lines()
        .filter_map(|l| l.split_once(':'))
        .filter(|(name, _)| name.trim().eq_ignore_ascii_case("sec-websocket-protocol"))
        .flat_map(|(_, v)| v.split(',').map(|p| p.trim().to_owned()))
        .filter(|p| !p.is_empty())
        .collect()
}

/// Decides on a client's request head (everything up to and including the blank line).
pub fn request(head: &[u8]) -> Handshake {
    let Ok(text) = std::str::from_utf8(head) else {
        return Handshake::Refused("the request head is not text".into());
    };
    let protocols = offered(text);
    if protocols.iter().any(|p| SDK.contains(&p.as_str())) {
        return Handshake::AsIs;
    }
    if protocols.iter().any(|p| p == LEGACY) {
        let renamed: Vec<String> = text
            .split("\r\n")
            .map(|line| match line.split_once(':') {
                Some((name, _)) if name.trim().eq_ignore_ascii_case("sec-websocket-protocol") => {
                    format!("{name}: {}", SDK[1])
                }
                _ => line.to_owned(),
            })
            .collect();
        return Handshake::Renamed(renamed.join("\r\n").into_bytes());
    }
    Handshake::Refused(if protocols.is_empty() {
        "the client asked for no WebSocket subprotocol (Sec-WebSocket-Protocol); this server speaks foxglove.sdk.v1 and foxglove.websocket.v1".into()
    } else {
        format!(
            "the client asked for {}; this server speaks foxglove.sdk.v1, foxglove.sdk.v1.1 and foxglove.websocket.v1",
            protocols.join(", ")
        )
    })
}

/// The SDK's response head with the subprotocol named as the client asked for it.
pub fn response(head: &[u8]) -> Vec<u8> {
    let text = String::from_utf8_lossy(head);
    text.split("\r\n")
        .map(|line| match line.split_once(':') {
            Some((name, _)) if name.trim().eq_ignore_ascii_case("sec-websocket-protocol") => {
                format!("{name}: {LEGACY}")
            }
            _ => line.to_owned(),
        })
        .collect::<Vec<_>>()
        .join("\r\n")
        .into_bytes()
}

/// Reads an HTTP head (up to and including `\r\n\r\n`); returns it and whatever came after.
async fn read_head(stream: &mut TcpStream) -> std::io::Result<(Vec<u8>, Vec<u8>)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    loop {
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = buf.split_off(end + 4);
            return Ok((buf, rest));
        }
        if buf.len() > MAX_HEAD {
            return Err(std::io::Error::other("the HTTP head is too long"));
        }
        let n = stream.read(&mut chunk).await?;
        if n == 0 {
            return Err(std::io::Error::other(
                "the connection closed during the handshake",
            ));
        }
        buf.extend_from_slice(&chunk[..n]);
    }
}

async fn refuse(mut client: TcpStream, peer: SocketAddr, reason: &str) {
    tracing::warn!("refused a WebSocket handshake from {peer}: {reason}");
    let body = format!("{reason}\n");
    let reply = format!(
        "HTTP/1.1 400 Bad Request\r\nContent-Type: text/plain; charset=utf-8\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    );
    let _ = client.write_all(reply.as_bytes()).await;
    let _ = client.shutdown().await;
}

/// One client connection: the handshake (renamed where needed), then bytes both ways.
async fn serve(mut client: TcpStream, peer: SocketAddr, sdk: SocketAddr) -> std::io::Result<()> {
    let (head, rest) = read_head(&mut client).await?;
    let (head, rename_back) = match request(&head) {
        Handshake::AsIs => (head, false),
        Handshake::Renamed(head) => (head, true),
        Handshake::Refused(reason) => {
            refuse(client, peer, &reason).await;
            return Ok(());
        }
    };
    let mut server = TcpStream::connect(sdk).await?;
    server.write_all(&head).await?;
    server.write_all(&rest).await?;
    let (response_head, after) = read_head(&mut server).await?;
    let response_head = if rename_back {
        response(&response_head)
    } else {
        response_head
    };
    client.write_all(&response_head).await?;
    client.write_all(&after).await?;
    tokio::io::copy_bidirectional(&mut client, &mut server).await?;
    Ok(())
}

/// Accepts connections on `listener` and serves each through the SDK's server at `sdk`.
pub async fn front(listener: TcpListener, sdk: SocketAddr) {
    loop {
        match listener.accept().await {
            Ok((client, peer)) => {
                tokio::spawn(async move {
                    if let Err(e) = serve(client, peer, sdk).await {
                        tracing::debug!("connection from {peer} ended: {e}");
                    }
                });
            }
            Err(e) => {
                tracing::warn!("cannot accept a connection: {e}");
                tokio::time::sleep(std::time::Duration::from_millis(100)).await;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "GET / HTTP/1.1\r\nHost: 127.0.0.1:8765\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n";

    fn with(protocols: &str) -> Vec<u8> {
        format!("{HEAD}Sec-WebSocket-Protocol: {protocols}\r\n\r\n").into_bytes()
    }

    #[test]
    fn each_name_of_the_protocol_is_taken() {
        assert_eq!(request(&with("foxglove.sdk.v1")), Handshake::AsIs);
        assert_eq!(
            request(&with("foxglove.sdk.v1.1, foxglove.sdk.v1")),
            Handshake::AsIs
        );
        let Handshake::Renamed(head) = request(&with("foxglove.websocket.v1")) else {
            panic!("not renamed")
        };
        let head = String::from_utf8(head).unwrap();
        assert!(
            head.contains("Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n"),
            "{head}"
        );
        assert!(head.ends_with("\r\n\r\n") && head.contains("Sec-WebSocket-Key: dGhl"));
        let back = response(
            b"HTTP/1.1 101 Switching Protocols\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n",
        );
        assert!(
            String::from_utf8(back)
                .unwrap()
                .contains("Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n")
        );
    }

    #[test]
    fn a_refusal_says_why() {
        let Handshake::Refused(reason) = request(&with("ros2.bridge")) else {
            panic!("accepted")
        };
        assert!(reason.contains("ros2.bridge") && reason.contains("foxglove.websocket.v1"));
        let Handshake::Refused(reason) = request(format!("{HEAD}\r\n").as_bytes()) else {
            panic!("accepted")
        };
        assert!(reason.contains("no WebSocket subprotocol"), "{reason}");
    }
}
