//! Certificate pinning over real quinn on 127.0.0.1:0: the right fingerprint
//! connects, a wrong one is refused, `Insecure` connects.

#![allow(clippy::unwrap_used)]

use std::time::Duration;

use crumple_client::{client_endpoint, connect, Pin};
use crumple_server::tls::ServerIdentity;

async fn server() -> (quinn::Endpoint, String) {
    let id = ServerIdentity::generate().unwrap();
    let ep = quinn::Endpoint::server(id.server_config().unwrap(), "127.0.0.1:0".parse().unwrap())
        .unwrap();
    let accept = ep.clone();
    tokio::spawn(async move {
        while let Some(incoming) = accept.accept().await {
            tokio::spawn(async move {
                if let Ok(c) = incoming.await {
                    let _ = c.closed().await;
                }
            });
        }
    });
    (ep, id.fingerprint)
}

#[tokio::test]
async fn pin_right_fingerprint_connects_wrong_is_refused() {
    tokio::time::timeout(Duration::from_secs(20), async {
        let (srv, fp) = server().await;
        let addr = srv.local_addr().unwrap();
        let ep = client_endpoint(addr).unwrap();

        let ok = connect(&ep, addr, Pin::from_hex(&fp).unwrap())
            .await
            .unwrap();
        assert_eq!(ok.remote_address(), addr);
        ok.close(0u32.into(), b"");

        let mut wrong = fp.into_bytes();
        wrong[0] = if wrong[0] == b'0' { b'1' } else { b'0' };
        let wrong = Pin::from_hex(std::str::from_utf8(&wrong).unwrap()).unwrap();
        let err = connect(&ep, addr, wrong).await.unwrap_err();
        assert!(err.to_string().contains("certificate"), "{err}");

        let insecure = connect(&ep, addr, Pin::Insecure).await.unwrap();
        insecure.close(0u32.into(), b"");
        srv.close(0u32.into(), b"");
    })
    .await
    .unwrap();
}

#[tokio::test]
async fn pin_another_servers_certificate_is_refused() {
    tokio::time::timeout(Duration::from_secs(20), async {
        let (srv, _) = server().await;
        let other = ServerIdentity::generate().unwrap();
        let addr = srv.local_addr().unwrap();
        let ep = client_endpoint(addr).unwrap();
        let pin = Pin::from_hex(&other.fingerprint).unwrap();
        assert!(connect(&ep, addr, pin).await.is_err());
    })
    .await
    .unwrap();
}
