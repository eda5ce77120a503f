//! pymodbus's TLS client, a client no one here wrote: the writer writes, a
//! reader gets exception 01 for writes, no certificate is refused.

use std::process::Command;

use crane_testkit::daemon;
use crane_testkit::tls::Issued;

use crate::fixture::{tool, Fixture, BIN};

const PYMODBUS_CLIENT: &str = r#"
import json, ssl, sys
import pymodbus
from pymodbus.client import ModbusTlsClient

host, port, ca, cert, key, hb = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5], int(sys.argv[6])
ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
ctx.load_verify_locations(ca)
# pymodbus's sync TLS client wraps the socket without server_hostname; the
# chain is still verified (CERT_REQUIRED) against the test's CA.
ctx.check_hostname = False
if cert:
    ctx.load_cert_chain(cert, key)
client = ModbusTlsClient(host, port=port, sslctx=ctx, timeout=2, retries=0)
out = {"version": pymodbus.__version__, "connected": bool(client.connect())}

def unit(call, *args, **kw):
    # pymodbus 3.10 renamed `slave` to `device_id`
    try:
        return call(*args, device_id=255, **kw)
    except TypeError:
        return call(*args, slave=255, **kw)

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
    std::fs::write(&script, PYMODBUS_CLIENT).unwrap();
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
