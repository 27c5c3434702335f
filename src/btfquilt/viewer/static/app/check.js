// A failed expectation: an Error whose message the page and the tests show as it is.
export function check(cond, message) {
  if (!cond) throw new Error(message);
}
