// The Foxglove protocol's reference client against servod-bridge: connects
// with FoxgloveClient's default subprotocol (foxglove.websocket.v1), waits
// for the server info and the advertisement of TOPIC, subscribes to it, and
// prints one JSON line when MESSAGES messages arrived (decoded as JSON), then
// exits 0. Exits 1 with the reason on an error or after TIMEOUT_S.
//
//   node client.mjs PORT TOPIC MESSAGES TIMEOUT_S
// The package is CommonJS: its named exports come through the default one.
import wsProtocol from "@foxglove/ws-protocol";
const { FoxgloveClient } = wsProtocol;
import WebSocket from "ws";

const [port, topic, wanted, timeoutS] = process.argv.slice(2);
const fail = (why) => {
  console.error(`foxglove client: ${why}`);
  process.exit(1);
};
setTimeout(() => fail(`timed out after ${timeoutS} s`), Number(timeoutS) * 1000);

const protocol = FoxgloveClient.SUPPORTED_SUBPROTOCOL;
const ws = new WebSocket(`ws://127.0.0.1:${port}`, [protocol]);
const client = new FoxgloveClient({ ws });
let serverName = null;
let channel = null;
const messages = [];

client.on("error", (e) => fail(`error: ${e?.message ?? e}`));
client.on("close", (e) => {
  if (messages.length < Number(wanted)) fail(`closed early: ${e?.code ?? ""} ${e?.reason ?? ""}`);
});
client.on("serverInfo", (info) => {
  serverName = info.name;
});
client.on("advertise", (channels) => {
  for (const c of channels) {
    if (c.topic === topic && channel === null) {
      channel = c;
      client.subscribe(c.id);
    }
  }
});
client.on("message", ({ data }) => {
  const text = new TextDecoder().decode(data);
  messages.push(JSON.parse(text));
  if (messages.length === Number(wanted)) {
    console.log(
      JSON.stringify({
        subprotocol: ws.protocol,
        offered: protocol,
        server: serverName,
        topic: channel.topic,
        encoding: channel.encoding,
        schemaEncoding: channel.schemaEncoding,
        messages: messages.length,
        last: messages[messages.length - 1],
      }),
    );
    client.close();
    process.exit(0);
  }
});
