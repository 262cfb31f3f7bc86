// The API's names: outcomes, failure reasons, trial and experiment states, built-in prediction and latency modes,
// each with a description. GET /api/vocabulary serves them from the Python enums (the one
// definition); the console fills these lists at start-up (app.js) and keeps no copy of its own.

import { get } from "./api.js";

export const OUTCOMES = []; // outcome names, in the server's order
export const FAILURE_REASONS = []; // why a trial did not succeed (a trial's ``reason``)
export const TRIAL_STATES = [];
export const EXPERIMENT_STATES = [];
export const PREDICTION_MODES = []; // the built-in ones; learned models come from GET /api/models
export const LATENCY_MODES = [];

const LISTS = { outcomes: OUTCOMES, failure_reasons: FAILURE_REASONS, trial_states: TRIAL_STATES, experiment_states: EXPERIMENT_STATES,
                prediction_modes: PREDICTION_MODES, latency_modes: LATENCY_MODES };
const descriptions = new Map(); // "outcomes:success" -> its description

/** Fetch the vocabulary and fill the lists in place (the pages hold references to them). */
export async function loadVocabulary() {
  const v = await get("/vocabulary", { quiet: true });
  for (const [key, list] of Object.entries(LISTS)) {
    const terms = v[key] || [];
    list.splice(0, list.length, ...terms.map((t) => t.name));
    for (const t of terms) descriptions.set(`${key}:${t.name}`, t.description);
  }
}

/** The server's description of an outcome ("" when unknown, e.g. before the vocabulary loaded). */
export function describeOutcome(name) { return descriptions.get(`outcomes:${name}`) || ""; }

/** The server's description of a failure reason ("" when unknown). */
export function describeReason(name) { return descriptions.get(`failure_reasons:${name}`) || ""; }
