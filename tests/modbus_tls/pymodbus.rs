//! pymodbus's TLS client, a client no one here wrote: the writer writes, a
//! reader gets exception 01 for writes, no certificate is refused.

use std::process::Command;

use crane_testkit::daemon::{self, Daemon};
use crane_testkit::tls::{self, Issued};

use crate::fixture::{tool, Fixture, BIN};

/// What both scripts share: a pymodbus TLS client for the test's CA (with a
/// certificate when one is given) and requests to unit 255.
const PYMODBUS_TLS: &str = r#"
import json, ssl, sys
import pymodbus
from pymodbus.client import ModbusTlsClient

def tls_client(host, port, ca, cert, key):
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.load_verify_locations(ca)
    # pymodbus's sync TLS client wraps the socket without server_hostname; the
    # chain is still verified (CERT_REQUIRED) against the test's CA.
    ctx.check_hostname = False
    if cert:
        ctx.load_cert_chain(cert, key)
    return ModbusTlsClient(host, port=port, sslctx=ctx, timeout=2, retries=0)

def unit(call, *args, **kw):
    # pymodbus 3.10 renamed `slave` to `device_id`
    try:
        return call(*args, device_id=255, **kw)
    except TypeError:
        return call(*args, slave=255, **kw)
"#;

const PYMODBUS_CLIENT: &str = r#"
host, port, ca, cert, key, hb = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5], int(sys.argv[6])
client = tls_client(host, port, ca, cert, key)
out = {"version": pymodbus.__version__, "connected": bool(client.connect())}

def outcome(rr):
    if rr.isError():
        return {"error": True, "exception_code": getattr(rr, "exception_code", None)}
    return {"error": False, "registers": list(getattr(rr, "registers", []) or [])}

try:
    out["read"] = outcome(unit(client.read_holding_registers, hb, count=20))
    out["write"] = outcome(unit(client.write_register, hb, 4242))
    out["write_multiple"] = outcome(unit(client.write_registers, hb, [4343]))
    out["read_after"] = outcome(unit(client.read_holding_registers, hb, count=1))
except Exception as e:
    out["exception"] = repr(e)
client.close()
print(json.dumps(out))
"#;

#[test]
fn pymodbus_tls_client_writer_writes_reader_gets_01_and_no_certificate_is_refused() {
    let Some(python) = tool("python3", &["-c", "import pymodbus"]) else {
        return;
    };
    let fx = Fixture::new("", "");
    let map = daemon::Map::from_binary(BIN, Some(&fx.config));
    let hb = map.addr("plc.heartbeat").to_string();
    let (_d, addr) = fx.start(&[]);
    let script = fx.dir.path().join("client.py");
    std::fs::write(&script, [PYMODBUS_TLS, PYMODBUS_CLIENT].concat()).unwrap();
    let run = |c: Option<&Issued>| -> serde_json::Value {
        let (cert, key) = c.map_or((String::new(), String::new()), |c| {
            (c.cert.display().to_string(), c.key.display().to_string())
        });
        let out = Command::new(&python)
            .arg(&script)
            .args(["127.0.0.1", &addr.port().to_string()])
            .arg(&fx.ca_path)
            .args([&cert, &key, &hb])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        serde_json::from_str(text.trim())
            .unwrap_or_else(|e| panic!("{e}: {text}{}", String::from_utf8_lossy(&out.stderr)))
    };
    let plc = run(Some(&fx.plc()));
    assert_eq!(plc["connected"], true, "{plc}");
    assert_eq!(plc["read"]["error"], false, "{plc}");
    assert_eq!(plc["write"]["error"], false, "{plc}");
    assert_eq!(plc["write_multiple"]["error"], false, "{plc}");
    assert_eq!(plc["read_after"]["registers"][0], 4343, "{plc}");

    let monitor = run(Some(&fx.monitor()));
    assert_eq!(monitor["read"]["error"], false, "{monitor}");
    assert_eq!(
        monitor["read"]["registers"].as_array().map(Vec::len),
        Some(20),
        "{monitor}"
    );
    assert_eq!(monitor["write"]["exception_code"], 1, "{monitor}");
    assert_eq!(monitor["write_multiple"]["exception_code"], 1, "{monitor}");
    assert_eq!(
        monitor["read_after"]["registers"][0], 4343,
        "nothing changed: {monitor}"
    );

    let anonymous = run(None);
    assert!(
        anonymous["connected"] == false
            || anonymous.get("exception").is_some()
            || anonymous["read"]["error"] == true,
        "a pymodbus client without certificate was served: {anonymous}"
    );
    assert!(anonymous["read"].get("registers").is_none(), "{anonymous}");
}

/// A PLC written with pymodbus over TLS (role `plc`): every 10 ms it reads the
/// block, runs a drive (0.15 s dead time, a 0.05 s first-order lag) and the
/// trolley on `trolley.speed_ref`, and writes the heartbeat, the rope length and
/// both lasers; then it commands one move and reports where the trolley stopped.
const PYMODBUS_PLC: &str = r#"
import collections, struct, time

host, port, ca, cert, key = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5]
addr = json.loads(sys.argv[6])
start_m, target_m = float(sys.argv[7]), float(sys.argv[8])
client = tls_client(host, port, ca, cert, key)
assert client.connect(), "TLS connect"

def ok(rr):
    assert not rr.isError(), rr
    return rr

def words(v):
    hi, lo = struct.unpack(">HH", struct.pack(">f", v))
    return [hi, lo]

def f32(regs, i):
    return struct.unpack(">f", struct.pack(">HH", regs[i], regs[i + 1]))[0]

lo, hi = min(addr.values()), max(addr.values()) + 2
DT, DEAD, LAG = 0.01, 0.15, 0.05
delay = collections.deque([(0.0, 0.0)])
x, v, hb, t0 = start_m, 0.0, 0, time.monotonic()
commanded, arrived_at, stage, fault, worst_gap = None, None, 0, 0, 0.0
last = t0
trace = []
while True:
    now = time.monotonic()
    # The trolley moves in real time, however long this cycle took.
    dt = min(now - last, 0.05)
    worst_gap = max(worst_gap, now - last)
    last = now
    t = now - t0
    regs = ok(unit(client.read_holding_registers, lo, count=hi - lo)).registers
    ref = f32(regs, addr["trolley.speed_ref"] - lo)
    stage, fault = regs[addr["trolley.stage"] - lo], regs[addr["trolley.fault"] - lo]
    delay.append((t + DEAD, ref))
    while len(delay) > 1 and delay[1][0] <= t:
        delay.popleft()
    v += (delay[0][1] - v) * min(dt / LAG, 1.0)
    x += v * dt
    trace.append((round(t, 3), round(ref, 4), round(x, 4), stage, round(v, 4)))
    hb = (hb + 1) & 0xFFFF
    ok(unit(client.write_register, addr["plc.heartbeat"], hb))
    ok(unit(client.write_registers, addr["hoist.rope_length"], words(4.0)))
    ok(unit(client.write_registers, addr["bridge.position"], words(1.0)))
    ok(unit(client.write_registers, addr["trolley.position"], words(x)))
    if commanded is None and t >= 1.0:
        ok(unit(client.write_registers, addr["trolley.target"], words(target_m)))
        ok(unit(client.write_registers, addr["trolley.command"], [1, 1]))
        commanded = t
    if commanded is not None and arrived_at is None and stage == 6:
        arrived_at = t
    if fault or (arrived_at is not None and t >= arrived_at + 2.0) or t > 40.0:
        break
    time.sleep(max(0.0, t0 + (round(t / DT) + 1) * DT - time.monotonic()))
client.close()
print(json.dumps({"stage": stage, "fault": fault, "error_mm": (x - target_m) * 1e3,
                  "time_s": None if arrived_at is None else arrived_at - commanded,
                  "worst_cycle_ms": worst_gap * 1e3}))
import os
if os.environ.get("PLC_TRACE"):
    for row in trace[::5]:
        print(row, file=sys.stderr)
"#;

#[test]
fn a_pymodbus_plc_moves_the_crane_over_tls_and_it_stops_within_5_mm() {
    let Some(python) = tool("python3", &["-c", "import pymodbus"]) else {
        return;
    };
    let fx = Fixture::new("", "");
    let map = daemon::Map::from_binary(BIN, Some(&fx.config));
    let names = [
        "plc.heartbeat",
        "hoist.rope_length",
        "bridge.position",
        "trolley.position",
        "trolley.target",
        "trolley.command",
        "trolley.speed_ref",
        "trolley.stage",
        "trolley.fault",
    ];
    let addr: serde_json::Map<String, serde_json::Value> = names
        .iter()
        .map(|n| (n.to_string(), map.addr(n).into()))
        .collect();
    assert_eq!(
        map.addr("trolley.command_seq"),
        map.addr("trolley.command") + 1
    );
    // `direct`: the move is 6 s instead of the paper profile's 13; `dead_time_s` the
    // delay this drive shows (dead time + lag), as commissioning measures it.
    let _d = Daemon::start_with_env(
        BIN,
        &["--config", fx.config.to_str().unwrap()],
        &[
            ("CRANE_PLANNER__AXES__TROLLEY__PROFILE", "direct"),
            ("CRANE_PLANNER__AXES__TROLLEY__DEAD_TIME_S", "0.2"),
        ],
    );
    let at = tls::tls_addr(&_d);
    let script = fx.dir.path().join("plc.py");
    std::fs::write(&script, [PYMODBUS_TLS, PYMODBUS_PLC].concat()).unwrap();
    let plc = fx.plc();
    let out = Command::new(&python)
        .arg(&script)
        .args(["127.0.0.1", &at.port().to_string()])
        .arg(&fx.ca_path)
        .arg(&plc.cert)
        .arg(&plc.key)
        .arg(serde_json::Value::Object(addr).to_string())
        .args(["1.0", "3.0"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let r: serde_json::Value = serde_json::from_str(text.trim())
        .unwrap_or_else(|e| panic!("{e}: {text}{}", String::from_utf8_lossy(&out.stderr)));
    eprintln!("{}", String::from_utf8_lossy(&out.stderr));
    eprintln!("pymodbus PLC over TLS, 2 m at rope 4 m: {r}");
    assert_eq!(r["fault"], 0, "{r}");
    assert_eq!(r["stage"], 6, "arrived: {r}");
    let e = r["error_mm"].as_f64().unwrap();
    assert!(e.abs() <= 5.0, "stopped {e:.1} mm from the target: {r}");
}
