"""Views of records for people: scenes of a verdict, automata pictures, plain-text explanations."""
