//! Which `Host` a request may name. A page of another site can have its DNS name answer
//! `127.0.0.1` (DNS rebinding) and then read from the viewer as its own origin; its requests
//! still carry that site's name in `Host`. So a viewer bound to a loopback address answers
//! only `localhost`, `127.0.0.1`, `[::1]` (and the bound address) with its port, and one
//! bound to another address only that address with its port. One bound to an unspecified
//! address (`0.0.0.0`, `::`) is reachable under any name the machine has and checks none
//! (`cargo xtask view` warns that such a run is public).

use std::net::IpAddr;

use crate::routes::Reply;

/// The `Host` values a viewer answers (`None`: any).
#[derive(Debug, Clone)]
pub(crate) struct Hosts(Option<Vec<String>>);

impl Hosts {
    /// The names for a viewer listening on `ip:port`.
    pub(crate) fn for_bind(ip: IpAddr, port: u16) -> Hosts {
        if ip.is_unspecified() {
            return Hosts(None);
        }
        let own = match ip {
            IpAddr::V4(v4) => v4.to_string(),
            IpAddr::V6(v6) => format!("[{v6}]"),
        };
        let mut names = vec![own];
        if ip.is_loopback() {
            names.extend(["localhost", "127.0.0.1", "[::1]"].map(String::from));
        }
        let mut hosts = Vec::new();
        for n in names {
            // A browser leaves out the default port.
            if port == 80 {
                hosts.push(n.clone());
            }
            hosts.push(format!("{n}:{port}"));
        }
        hosts.sort();
        hosts.dedup();
        Hosts(Some(hosts))
    }

    /// Whether a request naming `host` (its `Host` header; `None`: there was none) is
    /// answered; the refusal when not.
    pub(crate) fn check(&self, host: Option<&str>) -> Result<(), Reply> {
        let Some(allowed) = &self.0 else {
            return Ok(());
        };
        match host {
            None => Err(Reply::error(400, "the request has no Host header")),
            Some(h) if allowed.iter().any(|a| a.eq_ignore_ascii_case(h)) => Ok(()),
            Some(_) => Err(Reply::error(
                403,
                &format!(
                    "this viewer answers requests for {} only (DNS rebinding guard)",
                    allowed.join(", ")
                ),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_answers_its_names_with_the_port_only() {
        let h = Hosts::for_bind("127.0.0.1".parse().unwrap(), 8123);
        for ok in [
            "127.0.0.1:8123",
            "localhost:8123",
            "LOCALHOST:8123",
            "[::1]:8123",
        ] {
            assert!(h.check(Some(ok)).is_ok(), "{ok}");
        }
        for bad in [
            Some("evil.example:8123"),
            Some("127.0.0.1"),
            Some("127.0.0.1:80"),
            Some("localhost"),
            Some("127.0.0.1:8123.evil.example"),
            Some(""),
            None,
        ] {
            let status = h.check(bad).err().map(|r| r.status);
            assert!(matches!(status, Some(400 | 403)), "{bad:?}: {status:?}");
        }
        let h80 = Hosts::for_bind("::1".parse().unwrap(), 80);
        assert!(h80.check(Some("localhost")).is_ok() && h80.check(Some("[::1]:80")).is_ok());
    }

    #[test]
    fn another_address_answers_itself_and_unspecified_answers_any() {
        let h = Hosts::for_bind("192.168.1.7".parse().unwrap(), 9000);
        assert!(h.check(Some("192.168.1.7:9000")).is_ok());
        assert!(h.check(Some("localhost:9000")).is_err());
        let any = Hosts::for_bind("0.0.0.0".parse().unwrap(), 9000);
        assert!(any.check(Some("cat-box.local:9000")).is_ok() && any.check(None).is_ok());
    }
}
