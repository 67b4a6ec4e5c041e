//! Controller addresses (docs/controller.md): `ur://HOST` for UR's standard ports, `ur://HOST?dashboard=P&primary=P&
//! secondary=P&rtde=P` to name them; a port left out of the query is the standard one.

use std::fmt;
use std::str::FromStr;

pub const DASHBOARD_PORT: u16 = 29999;
pub const PRIMARY_PORT: u16 = 30001;
pub const SECONDARY_PORT: u16 = 30002;
pub const RTDE_PORT: u16 = 30004;

/// Where a controller's four interfaces listen.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControllerAddress {
    /// A host name, an IPv4 address, or an IPv6 address in brackets (`[::1]`).
    pub host: String,
    pub dashboard: u16,
    pub primary: u16,
    pub secondary: u16,
    pub rtde: u16,
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AddressError {
    #[error("{0:?} does not start with ur://")]
    Scheme(String),
    #[error("{0:?} has no host")]
    NoHost(String),
    #[error("{address:?}: {part:?} is not one of dashboard=P, primary=P, secondary=P, rtde=P")]
    BadQuery { address: String, part: String },
    #[error("{address:?}: {name} is given twice")]
    Repeated { address: String, name: String },
    #[error("{address:?}: port {value:?} is not a number from 0 to 65535")]
    BadPort { address: String, value: String },
    #[error("{address:?}: the host {host:?} is not a host name or an IP address")]
    BadHost { address: String, host: String },
}

impl ControllerAddress {
    /// The standard ports on `host`.
    pub fn standard(host: &str) -> ControllerAddress {
        ControllerAddress {
            host: host.to_string(),
            dashboard: DASHBOARD_PORT,
            primary: PRIMARY_PORT,
            secondary: SECONDARY_PORT,
            rtde: RTDE_PORT,
        }
    }

    pub fn is_standard(&self) -> bool {
        (self.dashboard, self.primary, self.secondary, self.rtde)
            == (DASHBOARD_PORT, PRIMARY_PORT, SECONDARY_PORT, RTDE_PORT)
    }

    /// `host:port` for one interface, as `TcpStream::connect` takes it.
    pub fn socket(&self, port: u16) -> String {
        format!("{}:{port}", self.host)
    }
}

fn valid_host(host: &str) -> bool {
    if let Some(inner) = host.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
        return inner.parse::<std::net::Ipv6Addr>().is_ok();
    }
    !host.is_empty()
        && host.len() <= 253
        && host.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'.' || b == b'-' || b == b'_')
}

impl FromStr for ControllerAddress {
    type Err = AddressError;

    fn from_str(s: &str) -> Result<ControllerAddress, AddressError> {
        let rest = s.strip_prefix("ur://").ok_or_else(|| AddressError::Scheme(s.to_string()))?;
        let (host, query) = rest.split_once('?').unwrap_or((rest, ""));
        let host = host.strip_suffix('/').unwrap_or(host);
        if host.is_empty() {
            return Err(AddressError::NoHost(s.to_string()));
        }
        if !valid_host(host) {
            return Err(AddressError::BadHost { address: s.to_string(), host: host.to_string() });
        }
        let mut a = ControllerAddress::standard(host);
        let mut seen = Vec::new();
        for part in query.split('&').filter(|p| !p.is_empty()) {
            let bad = || AddressError::BadQuery { address: s.to_string(), part: part.to_string() };
            let (name, value) = part.split_once('=').ok_or_else(bad)?;
            let port: u16 = value
                .parse()
                .map_err(|_| AddressError::BadPort { address: s.to_string(), value: value.to_string() })?;
            let slot = match name {
                "dashboard" => &mut a.dashboard,
                "primary" => &mut a.primary,
                "secondary" => &mut a.secondary,
                "rtde" => &mut a.rtde,
                _ => return Err(bad()),
            };
            if seen.contains(&name) {
                return Err(AddressError::Repeated { address: s.to_string(), name: name.to_string() });
            }
            seen.push(name);
            *slot = port;
        }
        Ok(a)
    }
}

impl fmt::Display for ControllerAddress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_standard() {
            write!(f, "ur://{}", self.host)
        } else {
            write!(
                f,
                "ur://{}?dashboard={}&primary={}&secondary={}&rtde={}",
                self.host, self.dashboard, self.primary, self.secondary, self.rtde
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_and_named_ports() {
        let a: ControllerAddress = "ur://192.168.1.10".parse().unwrap();
        assert_eq!(a, ControllerAddress::standard("192.168.1.10"));
        assert_eq!(a.to_string(), "ur://192.168.1.10");
        let s = "ur://127.0.0.1?dashboard=4000&primary=4001&secondary=4002&rtde=4004";
        let b: ControllerAddress = s.parse().unwrap();
        assert_eq!((b.dashboard, b.primary, b.secondary, b.rtde), (4000, 4001, 4002, 4004));
        assert_eq!(b.to_string(), s);
        assert_eq!(b.socket(b.rtde), "127.0.0.1:4004");
        let c: ControllerAddress = "ur://[::1]?rtde=0".parse().unwrap();
        assert_eq!((c.host.as_str(), c.rtde, c.primary), ("[::1]", 0, PRIMARY_PORT));
        assert_eq!(c.to_string(), "ur://[::1]?dashboard=29999&primary=30001&secondary=30002&rtde=0");
    }

    #[test]
    fn bad_addresses_say_why() {
        assert!(matches!("tcp://x".parse::<ControllerAddress>(), Err(AddressError::Scheme(_))));
        assert!(matches!("ur://".parse::<ControllerAddress>(), Err(AddressError::NoHost(_))));
        assert!(matches!("ur://x?rtde=70000".parse::<ControllerAddress>(), Err(AddressError::BadPort { .. })));
        assert!(matches!("ur://x?ftp=1".parse::<ControllerAddress>(), Err(AddressError::BadQuery { .. })));
        assert!(matches!("ur://x?rtde".parse::<ControllerAddress>(), Err(AddressError::BadQuery { .. })));
        assert!(matches!("ur://x?rtde=1&rtde=2".parse::<ControllerAddress>(), Err(AddressError::Repeated { .. })));
        assert!(matches!("ur://a b".parse::<ControllerAddress>(), Err(AddressError::BadHost { .. })));
        assert!(matches!("ur://[nope]".parse::<ControllerAddress>(), Err(AddressError::BadHost { .. })));
    }
}
