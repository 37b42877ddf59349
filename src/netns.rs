//! Hosts on one machine, for tests and benchmarks that need traffic between machines without
//! leaving this one: each host is a private network namespace with loopback and one veth
//! interface, `eth0`, at 10.77.0.(k+1)/24; the other ends of the veths are ports of one
//! bridge in a namespace of its own (the switch), so the hosts share a subnet, multicast
//! included. Nothing is attached to this machine's own interfaces, so no packet leaves it.
//!
//! A namespace lives as long as a process holds it: each is held by a sleeping child (`unshare
//! --net`), killed on drop, so the hosts go away with the value even if a test fails. Needs
//! root (CAP_NET_ADMIN and CAP_SYS_ADMIN), `unshare`, `nsenter` and `ip`; `nft` for loss.

use anyhow::{Context, Result, bail, ensure};
use std::io::{BufRead, BufReader};
use std::net::Ipv4Addr;
use std::process::{Child, Command, Stdio};

/// The hosts' subnet, 10.77.0.0/24: private addresses, reachable only inside the namespaces.
const SUBNET: [u8; 3] = [10, 77, 0];

pub struct VirtualHosts {
    // Held for the bridge's sake; dropped after the hosts (fields drop in order).
    hosts: Vec<Holder>,
    _switch: Holder,
}

impl VirtualHosts {
    /// `count` hosts joined by the switch, their links up.
    pub fn new(count: usize) -> Result<Self> {
        ensure!((1..=250).contains(&count), "1 to 250 hosts, not {count}");
        let switch =
            Holder::start("ip link add br0 type bridge mcast_snooping 0 && ip link set br0 up")?;
        let mut hosts = Vec::with_capacity(count);
        for k in 0..count {
            let host = Holder::start("true")?;
            let port = format!("port{k}");
            // Made inside the host, its far end moved straight into the switch: the pair's names
            // never appear in this machine's own namespace.
            host.run(&format!(
                "ip link add eth0 type veth peer name {port} netns {}",
                switch.pid()
            ))?;
            switch.run(&format!(
                "ip link set {port} master br0 && ip link set {port} up"
            ))?;
            let address = Self::address_of(k);
            host.run(&format!(
                "ip addr add {address}/24 dev eth0 && ip link set eth0 up && ip route add 224.0.0.0/4 dev eth0"
            ))?;
            hosts.push(host);
        }
        Ok(Self {
            hosts,
            _switch: switch,
        })
    }

    /// Host `k`'s address on the subnet.
    pub fn address(&self, k: usize) -> Ipv4Addr {
        Self::address_of(k)
    }

    fn address_of(k: usize) -> Ipv4Addr {
        let [a, b, c] = SUBNET;
        Ipv4Addr::new(a, b, c, k as u8 + 1)
    }

    /// `program` to be run on host `k` (nsenter executes it in place: the child is the
    /// program's own process, signals go to it).
    pub fn command(&self, k: usize, program: impl AsRef<std::ffi::OsStr>) -> Command {
        self.hosts[k].command(program)
    }

    /// Makes host `k` drop `percent`% of the packets it sends on its link, at random (nftables:
    /// this kernel has no `tc netem`, so loss is all that can be impaired; there is no delay).
    pub fn drop_randomly(&self, k: usize, percent: u32) -> Result<()> {
        ensure!(percent <= 100, "a percentage, not {percent}");
        self.impair(k, &format!("numgen random mod 100 '<' {percent}"))
    }

    /// Makes host `k` drop every `n`th packet it sends on its link: the same share as
    /// `drop_randomly(k, 100 / n)`, without the runs of losses chance brings, for tests that
    /// must not depend on it.
    pub fn drop_every(&self, k: usize, n: u32) -> Result<()> {
        ensure!(n > 0, "every 0th packet");
        self.impair(k, &format!("numgen inc mod {n} == 0"))
    }

    /// Drops what host `k` sends on its link where the nftables expression `matches` holds.
    fn impair(&self, k: usize, matches: &str) -> Result<()> {
        self.run(
            k,
            &format!(
                "nft add table inet impair && \
                 nft add chain inet impair out '{{ type filter hook output priority 0; }}' && \
                 nft add rule inet impair out oifname eth0 {matches} drop"
            ),
        )
        .context("cannot impair the link (nftables needed: launch_scripts/setup.sh installs it)")
    }

    /// Runs the shell command `script` on host `k`, failing with its error output if it fails.
    pub fn run(&self, k: usize, script: &str) -> Result<()> {
        self.hosts[k].run(script)
    }
}

/// A sleeping process in a network namespace of its own, with loopback up.
struct Holder(Child);

impl Holder {
    /// A new namespace, `setup` run in it before the process reports it is ready.
    fn start(setup: &str) -> Result<Self> {
        let script = format!("ip link set lo up && {setup} && echo up && exec sleep infinity");
        let mut child = Command::new("unshare")
            .args(["--net", "sh", "-c", &script])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .context("cannot run unshare: virtual hosts need util-linux")?;
        let mut line = String::new();
        let stdout = child.stdout.take().expect("piped");
        BufReader::new(stdout).read_line(&mut line)?;
        if line.trim() != "up" {
            let _ = child.kill();
            let output = child.wait_with_output()?;
            bail!(
                "cannot make a network namespace (root needed): {}",
                String::from_utf8_lossy(&output.stderr).trim()
            );
        }
        Ok(Self(child))
    }

    fn pid(&self) -> u32 {
        self.0.id()
    }

    /// `program` to be run inside this namespace.
    fn command(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut command = Command::new("nsenter");
        command
            .arg(format!("--net=/proc/{}/ns/net", self.pid()))
            .arg("--")
            .arg(program);
        command
    }

    fn run(&self, script: &str) -> Result<()> {
        let output = self
            .command("sh")
            .args(["-c", script])
            .output()
            .context("cannot run nsenter")?;
        ensure!(
            output.status.success(),
            "'{script}' failed: {}",
            String::from_utf8_lossy(&output.stderr).trim()
        );
        Ok(())
    }
}

impl Drop for Holder {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
